"""An actuated intersection with real traffic from Eclipse SUMO (optional: make setup-sumo).

ROS-free cores, built from the card's `scenario.signal.source: sumo` section:
- `scenario`: the reference intersection as SUMO input (nodes, edges, flows, the actuated
  program), written and converted with netconvert into the run directory;
- `intersection`: libsumo stepped on the bench's clock, the ego mirrored into it, SUMO's
  controller read back as eco_spat/1 documents and as the signal it really showed.
libsumo is imported only where a simulation starts, so everything else (the card's checks
included) works without it.
"""
