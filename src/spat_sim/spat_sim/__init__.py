"""Signal plan model, actuated red extension, V2X degradation and the SPaT generator; publishes /spat (eco_spat/1, codec in eco_common.spat_codec)."""
