# The reference plan as a plan file (eco_signal_plan/1); copy it for other intersections
# and pass it with plan_file:=/path/to/plan.yaml.
schema: eco_signal_plan/1
intersection_id: 1
group_id: 1
stop_line: 160.0
red_s: 34.8
yellow_s: 3.2
green_s: 55.1
red_offset_s: 0.0
