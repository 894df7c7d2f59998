"""OptoForce 3-axis force sensors through the OptoForce DAQ (serial): frames, reader, device."""
