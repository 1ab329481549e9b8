# GENERATED from the ParamSpecs of eval_recorder (eval_recorder.recorder_node:PARAMS): do not edit.
# To change a default, description or range, edit the spec and run
#   eco-params --write
# (`eco-params --check`, run by tests/test_param_files.py, fails while this file is not what the
# specs generate).
# Above each parameter: its description; [min, max]; choices; read-only.
eval_recorder:
  ros__parameters:
    # Bag directory; empty: runs/<UTC time>-recording
    output_dir: ''
    # Topics to record; [''] (empty) records every topic of the graph
    topics: ['']
    # Topics never recorded
    exclude_topics: ['']
    # MCAP chunk compression; one of: none, lz4, zstd
    compression: none
    # MCAP chunk size (bytes); [1024, 1073741824]
    chunk_size: 1048576
    # Close the open chunk at least this often (s); bounds what a SIGKILL loses; [0.0, 3600.0]
    flush_interval_s: 1.0
    # Split the bag at this file size (0: never); [0, 1125899906842624]
    max_bag_size_bytes: 0
    # Split the bag after this long (0: never); [0.0, 10000000.0]
    max_bag_duration_s: 0.0
    # History depth of the recording subscriptions; [1, 100000]
    subscription_depth: 10000
    # Messages buffered for the writer before drops; [100, 10000000]
    max_queue: 200000
    # How often new topics are looked for (s); [0.05, 60.0]
    discovery_period_s: 0.5
    # Also write the CAN trace to can.log (candump format)
    can_log: false
    # python-can interface for the trace (empty: ECO_CAN_INTERFACE or the machine default)
    can_interface: ''
    # python-can channel for the trace (empty: default)
    can_channel: ''
    # Resolved test card (card.yaml) stored in the bag
    card_file: ''
    # YAML of the other nodes' resolved parameters, stored in the bag
    parameters_file: ''
