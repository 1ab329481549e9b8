# Defaults of eval_recorder_node (every parameter is a ParamSpec in recorder_node.py).
eval_recorder:
  ros__parameters:
    output_dir: ''            # empty: runs/<UTC time>-recording
    topics: ['']              # [''] = every topic of the graph
    exclude_topics: ['']
    compression: none         # none | lz4 | zstd (MCAP chunk compression)
    chunk_size: 1048576
    flush_interval_s: 1.0     # a SIGKILL loses at most this much
    max_bag_size_bytes: 0     # 0 = no split
    max_bag_duration_s: 0.0   # 0 = no split
    subscription_depth: 10000  # 2 s of a 5 kHz topic: rides out scheduling stalls
    max_queue: 200000
    discovery_period_s: 0.5
    can_log: false
    can_interface: ''
    can_channel: ''
    card_file: ''
    parameters_file: ''
