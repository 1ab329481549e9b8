# Default vehicle: a mid-size passenger car (D segment, e.g. a 2.0 l petrol saloon/estate).
# Figures are representative round numbers, not one model's homologation data:
#   mass          1500 kg   curb ~1430 kg + driver and fuel
#   Cd*A          0.65 m^2  Cd 0.29 x frontal area 2.25 m^2
#   Crr           0.010     passenger-car tyres on dry asphalt (0.008..0.012 typical)
#   drive force   4500 N    launch limit ~2.9 m/s^2 (first-gear wheel torque / traction)
#   drive power   110 kW    -> force-limited up to 24.4 m/s, power-limited above;
#                           0-100 km/h ~10.6 s, top speed ~62 m/s with these resistances
#   rotating mass 1.04      wheels, driveline inertia as +4 % equivalent mass
#   brake         8 m/s^2   service-brake capacity on dry asphalt (~0.8 g)
#   powertrain    tau 0.25 s + dead time 0.05 s (throttle-by-wire, torque build-up)
#   brake         tau 0.15 s + dead time 0.03 s (hydraulic pressure build-up)
# Pedal map: pedal % -> fraction of the available drive force (progressive, as production
# pedal maps are for drivability). The inverse is params.throttle_for_force(force, v).
name: default
mass_kg: 1500.0
rotating_mass_factor: 1.04
drag_area_m2: 0.65
air_density_kg_m3: 1.2
rolling_resistance_coeff: 0.010
gravity_m_s2: 9.81
max_drive_force_n: 4500.0
max_drive_power_w: 110000.0
throttle_map_pct:            [0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0]
throttle_map_force_fraction: [0.0, 0.05, 0.12, 0.20, 0.30, 0.40, 0.50, 0.62, 0.75, 0.87, 1.00]
max_brake_decel: 8.0
throttle_tau_s: 0.25
throttle_dead_time_s: 0.05
brake_tau_s: 0.15
brake_dead_time_s: 0.03
# Road grade in percent (rise/run x 100), positive uphill. grade_profile, when not empty,
# replaces grade_pct: [[s_m, grade_pct], ...] with s increasing, linear in between and
# constant beyond the ends.
grade_pct: 0.0
grade_profile: []
