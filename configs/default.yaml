# The default CPU profile: sized for a 2-core laptop-class machine.
seed: 0
