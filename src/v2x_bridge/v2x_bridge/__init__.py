"""v2x_bridge: standard SPaT (ETSI SPATEM; SAE J2735 where its ASN.1 is supplied) from an
on-board unit over UDP, decoded into eco_spat/1 on /spat, and the RSU emulator's encoder."""
