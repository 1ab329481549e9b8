"""Signal plan model, actuated red extension, V2X degradation and the eco_spat/1 SPaT codec; publishes /spat."""
