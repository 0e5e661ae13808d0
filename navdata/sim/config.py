"""The simulator's configuration: the configs and cause codes of the shared contract
(`navdata.spec`, their one home), under the name the simulator's users import."""

from navdata.spec import (
    CAUSE_COLLISION,
    CAUSE_NAMES,
    CAUSE_RUNNING,
    CAUSE_SUCCESS,
    CAUSE_TIMEOUT,
    REWARD_TERMS,
    STATE_DIM,
    LidarConfig,
    RewardConfig,
    RobotConfig,
    SimConfig,
    config_from_dict,
)

__all__ = [
    "CAUSE_COLLISION",
    "CAUSE_NAMES",
    "CAUSE_RUNNING",
    "CAUSE_SUCCESS",
    "CAUSE_TIMEOUT",
    "REWARD_TERMS",
    "STATE_DIM",
    "LidarConfig",
    "RewardConfig",
    "RobotConfig",
    "SimConfig",
    "config_from_dict",
]
