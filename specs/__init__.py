"""The GR(1) spec files (data, not code); installed as ``gaitopt_specs`` so the CLI finds them."""
