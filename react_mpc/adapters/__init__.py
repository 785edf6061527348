"""Drop-in adapters to the simulators people use (optional extras): ``highway_env``."""
