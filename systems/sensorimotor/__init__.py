"""Models of the human nervous system in the control loop: feedback delays, sensory and motor noise,
and the predictors and estimators that compensate for them."""
