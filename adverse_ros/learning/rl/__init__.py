"""Training of the RL driver: behaviour cloning on expert demonstrations, then PPO on the
gymnasium env (stable-baselines3), then export of the best snapshot to ``weights/rl.pt``
(the ``rl`` driver drives it only if it is a PPO snapshot; the cloned one ships as
``weights/bc_small.pt``, the ``bc_small`` driver).

``python -m adverse_ros.learning.rl`` (``make train-rl``) runs the whole pipeline.
"""
