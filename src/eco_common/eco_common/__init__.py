"""The bench's shared vehicle-side vocabulary: topics and QoS, parameters, node entry point, trajectory types, plan messages, the eco_spat/1 codec, the fuel and utility model."""
