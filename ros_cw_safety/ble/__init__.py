"""BLE iBeacon input: advertisement parsing, worker registry, ranging, the bleak scanner."""
