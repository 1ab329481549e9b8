"""The reference intersection as a SUMO scenario: geometry, demand and the actuated program.

Four arms around one junction `C`. The ego's approach is the minor road from the west
(edge `W2C`, one lane, its stop line at the bench's `stop_line`); the major road runs
north-south with `major_lanes` lanes each way. Movements are named `FROM-TO` by arm
(`N-S` is the southbound through movement, `W-E` the ego's). Demand is vehicles per hour
per movement, drawn at random (a Bernoulli draw each second, SUMO's `probability` flow),
so the seed decides the gaps that the actuated controller reacts to. Demand on the ego's
own movement (`with_queue`) puts vehicles ahead of it: they enter where its approach lane
begins (SUMO inserts a vehicle only where it fits, the ego included), so the ones ahead of
the ego are those already on the approach when the bench starts.

The program is the one netconvert builds for an `actuated` junction (detectors
`detector_gap_s` ahead of each stop line, greens extended while vehicles arrive within
`max_gap_s`), with its phase durations set from the card: every phase in which the ego's
movement is green gets the minor green's [min, max], every other green phase the major
green's, every yellow `yellow_s` and every all-red `all_red_s`. The ego's red is then the
major green plus the yellows and all-reds around it: at least
`major_green.min_s + yellow_s + 2 all_red_s` (34.8 s by default, the reference red) and at
most 6 s more, which is the range of the study's red extensions.
"""
from __future__ import annotations

import math
import shutil
import subprocess
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

from eco_common.errors import FieldError
from eco_common.formatting import did_you_mean

ARMS = ('N', 'E', 'S', 'W')
EGO_MOVEMENT = 'W-E'
MOVEMENTS = tuple(f'{a}-{b}' for a in ARMS for b in ARMS if a != b)
TLS_ID = 'C'
EGO_ID = 'ego'
EGO_APPROACH, EGO_EXIT = 'W2C', 'C2E'
MAJOR_ARMS = ('N', 'S')
# A demand level is the major road's through flow, both directions together: `--demand X`
# sets N-S and S-N to X/2 veh/h each.
MAJOR_THROUGH = ('N-S', 'S-N')
ARM_LENGTH_M = 250.0          # the arms other than the ego's approach
APPROACH_EXTRA_M = 60.0       # the ego's approach begins this far before s = 0


class ScenarioError(FieldError):
    """A SUMO scenario setting is invalid; names the card key and the reason."""


def _number(key: str, value, low: float = 0.0, strict: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(key, f'must be a finite number, got {value!r}')
    if value < low or (strict and value == low):
        raise ScenarioError(key, f'must be {">" if strict else ">="} {low:g}, got {value!r}')
    return float(value)


@dataclass(frozen=True)
class GreenBounds:
    min_s: float
    max_s: float


@dataclass(frozen=True)
class SumoScenario:
    """Everything SUMO needs for one run; `KEY` names the card section the errors name."""
    stop_line: float = 160.0
    start_s: float = -10.0                  # where the ego enters (bench s)
    major_lanes: int = 2
    major_speed: float = 13.89              # m/s (50 km/h)
    minor_speed: float = 13.89
    demand: Mapping[str, float] = field(default_factory=lambda: {
        'N-S': 450.0, 'S-N': 450.0, 'E-W': 60.0})
    major_green: GreenBounds = GreenBounds(27.6, 33.6)
    minor_green: GreenBounds = GreenBounds(15.0, 55.1)
    yellow_s: float = 3.2
    all_red_s: float = 2.0
    max_gap_s: float = 3.0                  # a green is extended while vehicles come closer
    detector_gap_s: float = 2.0             # detector distance ahead of the line, in s of travel
    step_s: float = 0.1
    seed: int = 1
    KEY = 'scenario.signal.sumo'

    def __post_init__(self):
        k = self.KEY
        for name in ('stop_line', 'major_speed', 'minor_speed', 'yellow_s', 'max_gap_s',
                     'detector_gap_s', 'step_s'):
            _number(f'{k}.{name}', getattr(self, name), 0.0, strict=True)
        _number(f'{k}.all_red_s', self.all_red_s)
        if isinstance(self.major_lanes, bool) or not isinstance(self.major_lanes, int) \
                or not 1 <= self.major_lanes <= 4:
            raise ScenarioError(f'{k}.major_lanes', f'must be an integer 1-4, got '
                                f'{self.major_lanes!r}')
        if not -APPROACH_EXTRA_M < self.start_s < self.stop_line:
            raise ScenarioError('vehicle.start_s', f'must lie on the approach '
                                f'({-APPROACH_EXTRA_M:g} < s < {self.stop_line:g})')
        for name in ('major_green', 'minor_green'):
            bounds = getattr(self, name)
            low = _number(f'{k}.{name}.min_s', bounds.min_s, 0.0, strict=True)
            high = _number(f'{k}.{name}.max_s', bounds.max_s, 0.0, strict=True)
            if low > high:
                raise ScenarioError(f'{k}.{name}', f'minDur {low:g} s > maxDur {high:g} s: '
                                    'the actuated program could never end the phase in range')
        if not isinstance(self.demand, Mapping):
            raise ScenarioError(f'{k}.demand', 'must map movements (e.g. N-S) to veh/h')
        for movement, vph in self.demand.items():
            if movement not in MOVEMENTS:
                raise ScenarioError(f'{k}.demand.{movement}', f'unknown movement'
                                    f'{did_you_mean(str(movement), MOVEMENTS)}; movements are '
                                    f'FROM-TO of the arms {"/".join(ARMS)}')
            if _number(f'{k}.demand.{movement}', vph) > 3600.0:
                raise ScenarioError(f'{k}.demand.{movement}', f'{vph:g} veh/h is more than one '
                                    'vehicle a second, which a single flow cannot insert')

    @property
    def ego_red_min_s(self) -> float:
        """The shortest red the ego can see: the major green at its minimum, the yellows
        and all-reds on both sides (the reference red, 34.8 s, by default)."""
        return self.major_green.min_s + self.yellow_s + 2 * self.all_red_s

    def with_demand(self, major_vph: float) -> SumoScenario:
        """This scenario with `major_vph` veh/h through the major road (both directions
        together, split evenly)."""
        share = float(major_vph) / len(MAJOR_THROUGH)
        return replace(self, demand={**self.demand, **{m: share for m in MAJOR_THROUGH}})

    @property
    def major_demand(self) -> float:
        """The demand level: veh/h through the major road, both directions."""
        return sum(float(self.demand.get(m, 0.0)) for m in MAJOR_THROUGH)

    def with_queue(self, ego_vph: float) -> SumoScenario:
        """This scenario with `ego_vph` veh/h on the ego's own movement (W-E): the vehicles
        ahead of it on its approach (0: none). Checked as every demand is."""
        return replace(self, demand={**self.demand, EGO_MOVEMENT: ego_vph})

    @property
    def queue_demand(self) -> float:
        """veh/h on the ego's own movement (W-E), the traffic that queues ahead of it."""
        return float(self.demand.get(EGO_MOVEMENT, 0.0) or 0.0)


def movement_of_ego_in(demand: Mapping[str, float]) -> bool:
    """Whether `demand` puts traffic on the ego's own movement (a queue ahead of it)."""
    return float(demand.get(EGO_MOVEMENT, 0.0) or 0.0) > 0.0


# ------------------------------------------------------------------ writing the network

@dataclass(frozen=True)
class BuiltScenario:
    """The SUMO files of one run, and what the bench needs to know about them."""
    directory: Path
    net_file: Path
    route_file: Path
    config_file: Path
    approach_lane_length: float   # W2C_0 after netconvert: its end is the stop line
    ego_link: int                 # the ego's link index in the program's state strings
    x_stop_line: float            # network x of the stop line (the ego drives along +x)
    y_ego_lane: float
    x_exit_end: float             # network x where the ego's exit lane C2E_0 ends


def netconvert_binary() -> str:
    """netconvert of the eclipse-sumo wheel (libsumo's own SUMO_HOME has no binaries)."""
    try:
        import sumo  # the eclipse-sumo wheel
        candidate = Path(sumo.SUMO_HOME) / 'bin' / 'netconvert'
        if candidate.exists():
            return str(candidate)
    except ImportError:
        pass
    found = shutil.which('netconvert')
    if not found:
        raise ScenarioError('scenario.signal.source', 'sumo needs SUMO: run make setup-sumo '
                            '(or install eclipse-sumo)')
    return found


def _write(path: Path, root: ET.Element) -> None:
    ET.indent(root)
    path.write_text(ET.tostring(root, encoding='unicode') + '\n')


def build(scenario: SumoScenario, directory: str | Path) -> BuiltScenario:
    """Write the scenario into `directory` and convert it; raises ScenarioError when
    netconvert refuses it (its message on one line)."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    approach = scenario.stop_line + APPROACH_EXTRA_M
    positions = {'C': (0.0, 0.0), 'N': (0.0, ARM_LENGTH_M), 'S': (0.0, -ARM_LENGTH_M),
                 'E': (ARM_LENGTH_M, 0.0), 'W': (-approach, 0.0)}
    nodes = ET.Element('nodes')
    for name, (x, y) in positions.items():
        ET.SubElement(nodes, 'node', id=name, x=f'{x:.2f}', y=f'{y:.2f}',
                      type='traffic_light' if name == 'C' else 'priority',
                      **({'tlType': 'actuated'} if name == 'C' else {}))
    edges = ET.Element('edges')
    for arm in ARMS:
        major = arm in MAJOR_ARMS
        lanes = scenario.major_lanes if major else 1
        speed = scenario.major_speed if major else scenario.minor_speed
        for a, b in ((arm, 'C'), ('C', arm)):
            ET.SubElement(edges, 'edge', id=f'{a}2{b}', attrib={
                'from': a, 'to': b, 'numLanes': str(lanes), 'speed': f'{speed:.3f}',
                'priority': '3' if major else '1'})
    nod, edg = out / 'intersection.nod.xml', out / 'intersection.edg.xml'
    _write(nod, nodes)
    _write(edg, edges)
    net = out / 'intersection.net.xml'
    cmd = [netconvert_binary(), '--node-files', str(nod), '--edge-files', str(edg),
           '--output-file', str(net), '--no-turnarounds', 'true',
           # netconvert takes whole seconds here; the phases get the card's durations after
           '--tls.default-type', 'actuated', '--tls.yellow.time', '3',
           '--tls.allred.time', '1' if scenario.all_red_s > 0 else '0',
           '--tls.left-green.time', '0',
           '--no-warnings', 'true']
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=60, check=False)
    if done.returncode != 0 or not net.exists():
        first = (done.stderr or done.stdout).strip().splitlines()
        raise ScenarioError(scenario.KEY, f'netconvert failed: {first[0] if first else done.returncode}')
    ego_link, x_stop, y_lane, lane_length, x_end = _set_program(net, scenario)
    routes = out / 'intersection.rou.xml'
    _write(routes, _routes(scenario))
    config = out / 'intersection.sumocfg'
    _write(config, _config(net, routes, scenario))
    return BuiltScenario(out, net, routes, config, lane_length, ego_link, x_stop, y_lane, x_end)


def _set_program(net: Path, scenario: SumoScenario) -> tuple[int, float, float, float, float]:
    """Give the generated actuated program the card's durations and detector settings."""
    tree = ET.parse(net)
    root = tree.getroot()
    ego_link = None
    for conn in root.iter('connection'):
        if conn.get('from') == EGO_APPROACH and conn.get('to') == EGO_EXIT \
                and conn.get('tl') == TLS_ID:
            ego_link = int(conn.get('linkIndex'))
    lane = next(ln for ln in root.iter('lane') if ln.get('id') == f'{EGO_APPROACH}_0')
    shape = [tuple(map(float, p.split(','))) for p in lane.get('shape').split()]
    x_stop, y_lane = shape[-1]
    exit_lane = next(ln for ln in root.iter('lane') if ln.get('id') == f'{EGO_EXIT}_0')
    x_end = float(exit_lane.get('shape').split()[-1].split(',')[0])
    logic = next(root.iter('tlLogic'))
    if ego_link is None or logic.get('type') != 'actuated':
        raise ScenarioError(scenario.KEY, 'netconvert built no actuated program for W-E')
    for phase in logic.findall('phase'):
        state = phase.get('state')
        if 'y' in state.lower():
            low = high = scenario.yellow_s
        elif 'g' not in state.lower():
            low = high = scenario.all_red_s
        elif state[ego_link] in 'Gg':
            low, high = scenario.minor_green.min_s, scenario.minor_green.max_s
        else:
            low, high = scenario.major_green.min_s, scenario.major_green.max_s
        phase.set('duration', f'{low:g}')
        phase.set('minDur', f'{low:g}')
        phase.set('maxDur', f'{high:g}')
    for param in logic.findall('param'):
        logic.remove(param)
    for key, value in (('max-gap', scenario.max_gap_s), ('detector-gap', scenario.detector_gap_s)):
        ET.SubElement(logic, 'param', key=key, value=f'{value:g}')
    tree.write(net)
    return ego_link, x_stop, y_lane, float(lane.get('length')), x_end


def _routes(scenario: SumoScenario) -> ET.Element:
    root = ET.Element('routes')
    ET.SubElement(root, 'vType', id='car', accel='2.6', decel='4.5', sigma='0.5',
                  length='5', minGap='2.5', maxSpeed='20')
    ET.SubElement(root, 'vType', id='ego_type', accel='3.0', decel='6.0', sigma='0',
                  length='4.6', minGap='2.5', maxSpeed='20', color='1,0,0')
    ET.SubElement(root, 'route', id='ego_route', edges=f'{EGO_APPROACH} {EGO_EXIT}')
    for movement in sorted(scenario.demand):
        vph = float(scenario.demand[movement])
        if vph <= 0.0:
            continue
        a, b = movement.split('-')
        ET.SubElement(root, 'flow', id=f'f_{a}{b}', type='car', begin='0', end='1e9',
                      probability=f'{vph / 3600.0:.6f}', departLane='best',
                      departSpeed='max', attrib={'from': f'{a}2C', 'to': f'C2{b}'})
    return root


def _config(net: Path, routes: Path, scenario: SumoScenario) -> ET.Element:
    root = ET.Element('configuration')
    inp = ET.SubElement(root, 'input')
    ET.SubElement(inp, 'net-file', value=net.name)
    ET.SubElement(inp, 'route-files', value=routes.name)
    time = ET.SubElement(root, 'time')
    ET.SubElement(time, 'step-length', value=f'{scenario.step_s:g}')
    rnd = ET.SubElement(root, 'random_number')
    ET.SubElement(rnd, 'seed', value=str(int(scenario.seed)))
    return root
