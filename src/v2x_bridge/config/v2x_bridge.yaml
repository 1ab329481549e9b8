# GENERATED from the ParamSpecs of v2x_bridge (v2x_bridge.node:PARAMS): do not edit. To change a
# default, description or range, edit the spec and run
#   eco-params --write
# (`eco-params --check`, run by tests/test_param_files.py, fails while this file is not what the
# specs generate).
# Above each parameter: its description; [min, max]; choices; read-only.
# Started by eco-run where the card sets scenario.v2x.transport; in a vehicle, point the OBU
# forwarder at listen_address:port (docs/V2X.md).
v2x_bridge:
  ros__parameters:
    # address the UDP socket binds (the OBU forwarder's destination); 0.0.0.0: every interface;
    #   read-only
    listen_address: 127.0.0.1
    # UDP port of the forwarded SPaT; [1, 65535]; read-only
    port: 4400
    # etsi_spatem: ETSI TS 103 301 SPATEM (pycrate); j2735: SAE J2735 MessageFrame SPaT, compiled
    #   from j2735_asn1 (asn1tools); one of: etsi_spatem, j2735; read-only
    format: etsi_spatem
    # format j2735: the ASN.1 files of J2735 (SAE licenses them; the bench cannot ship them);
    #   read-only
    j2735_asn1: ['']
    # format j2735: the frame type; read-only
    j2735_frame_type: MessageFrame
    # format j2735: the SPaT type of the frame value; read-only
    j2735_spat_type: SPAT
    # the intersection taken from the message (IntersectionID); [0, 65535]; read-only
    intersection_id: 1
    # signal groups of the ego's approach put into the document; read-only
    group_ids: [1]
    # stop line position s (m): SPATEM does not carry it (MAPEM does); the card gives it; [0.0,
    #   100000.0]; read-only
    stop_line: 160.0
    # a larger datagram is refused before decoding; [8, 65507]; read-only
    max_datagram_bytes: 2048
    # bytes of the OBU forwarder's own header before the message; [0, 1024]; read-only
    payload_offset: 0
    # measured: times are moved by the receiver clock offset measured from the messages' times;
    #   none: the vehicle clock is trusted (GNSS or PTP disciplined); both report the offset; one
    #   of: measured, none; read-only
    clock_mode: measured
    # a receiver clock further off than this is a fault: the datagrams are refused (clock_offset);
    #   [0.0, 60.0]; read-only
    max_clock_offset_s: 1.0
    # a datagram may arrive this much later than its message time (plus the clock offset) before it
    #   is refused; [0.0, 60.0]; read-only
    max_delivery_s: 1.0
    # datagrams over which the clock offset is the lower envelope; [1, 10000]; read-only
    offset_window: 32
    # a second source holds /spat back until this long without new evidence
    #   (eco_common.spat_trust); [0.1, 60.0]; read-only
    clear_after_s: 2.0
    # period of /v2x/status (s); [0.05, 60.0]; read-only
    status_period_s: 1.0
