# The paper's arm in its state-space form (DESIGN §7.6): x2' = -4.905 sin x1 - 0.2 x2 + 0.1 (u + d).
# Each constant may also be a list with one value per follower.
_target_: drcc_torch.models.systems.SingleLinkArm
gravity: 4.905
damping: 0.2
gain: 0.1
