"""Training of the RL driver: behaviour cloning on expert demonstrations, then PPO on the
gymnasium env (stable-baselines3), then export of the actor to ``weights/rl.pt``.

``python -m adverse_ros.learning.rl`` (``make train-rl``) runs the whole pipeline.
"""
