# The paper's arm in its state-space form (DESIGN §7.6): x2' = -4.905 sin x1 - 0.2 x2 + 0.1 (u + d).
# Each constant may also be a list with one value per follower.
_target_: drcc_torch.models.systems.SingleLinkArm
gravity: 4.905    # 1/s^2: x2' gets -gravity sin x1, the state-space form's (Table I in (30) gives -4.9, DESIGN §7.6)
damping: 0.2      # 1/s: x2' gets -damping x2 (D/G of (30))
gain: 0.1         # x2' gets gain (u + d), 1/G of (30); |gain| is the input bound Gbar of Assumption 2
