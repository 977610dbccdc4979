# Every monomial of even total degree 2..degree: the quadratic block first (E_k^2, then E_kE_l, k<l), then
# each degree 4, 6, ... block with exponent tuples in descending lexicographic order (E1^4, E1^3E2, ..., En^4).
# n = 2, degree 4: [E1^2, E2^2, E1E2, E1^4, E1^3E2, E1^2E2^2, E1E2^3, E2^4]; degree 2 is the quadratic critic.
_target_: drcc_torch.models.critics.PolynomialCritic
state_dim: ???                  # n, filled in from the system
degree: 4                       # the highest total degree, even and >= 2 (2: the quadratic critic)
init_weights: ${init.weights}   # a scalar sets the quadratic block ...
init_higher: 0.0                # ... and the degree >= 4 weights start here
