"""The muscle-actuated variant's controller: muscle activations from the torque controller's plans."""
