"""MJCF models of the emrl suite, shipped inside the wheel as `suite.models`."""
