"""Linear analysis of the closed loop: the compiled sample map (plant + controller) linearized about an operating
point into a discrete ``control.StateSpace`` with named signals, its modes (poles, damping, time constants, and
which are physical, constraint-stabilization or adaptation modes), responses from a joint-torque disturbance to
the errors, and gain design on the linearized error dynamics. Numeric: it evaluates Jacobians that the engine's
CasADi functions provide."""
