# Forward Euler, first order (1 evaluation per step).
_target_: drcc_torch.sim.integrators.Euler
