"""Topic contract of gear_twin: names, QoS, codecs (common_interfaces types only) and bag I/O."""
