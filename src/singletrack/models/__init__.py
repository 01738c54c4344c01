"""The two models' steps and their phases.

:mod:`models.wheels` is the default variant's step (wheel spin, transient slip, PAC2002,
driver aids), :mod:`models.report` the thesis variant's (the report's model, frozen). Each
step is a short sequence of phases; the phases are owned by the subsystem modules beside
them (events, road, powertrain, brakes, axles, aids, body, outputs), which read the state,
inputs and parameter arrays and call the equations of :mod:`singletrack.physics` (pure
functions of scalars). The kernels enter through :mod:`singletrack.vehicle`.
"""
