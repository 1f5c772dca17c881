"""Hardware I/O (Dynamixel bus, IMUs, gloves), calibration and `acef doctor`.

Their emulators are in `acef.emulators`."""
