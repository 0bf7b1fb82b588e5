"""DQN training with stable-baselines3: configs as data, callbacks, the `mjcyl train` entry point."""

from mjcyl.training.config import CONFIGS, FAST, PAPER, TrainConfig, get_config
from mjcyl.training.train import train

__all__ = ["CONFIGS", "FAST", "PAPER", "TrainConfig", "get_config", "train"]
