# The classical fourth-order Runge-Kutta scheme (4 evaluations of the vector field per step).
_target_: drcc_torch.sim.integrators.RK4
