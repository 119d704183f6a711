"""The reward the learner trains on (paper eq. 1 with the episodic bonus of appendix A.2):

    r_t = ext_coeff * r_env_t  +  beta * r_int(c_t) / N(c_t)^z

c_t is the caption the action produced (the message of the next observation), and N(c_t) is how
often c_t has been seen so far in the episode (>= 1), so repeating a caption pays less and less;
z = 3 in every experiment of the paper. ext_coeff is 0.1 for Score and 10 for the sparse tasks.
"""

from dataclasses import dataclass

import numpy as np

from trainer.envs.captions import decode_caption

MESSAGE_BYTES = 256


@dataclass(frozen=True)
class RewardConfig:
    ext_coeff: float
    beta: float
    count_exponent: float = 3.0


def decode_captions(messages: np.ndarray) -> tuple[list[str], np.ndarray]:
    """Unique captions of a (N, 256) uint8 message array, and each row's index into them."""
    rows = np.ascontiguousarray(messages, dtype=np.uint8).reshape(-1, MESSAGE_BYTES)
    unique_rows, inverse = np.unique(
        rows.view(np.dtype((np.void, MESSAGE_BYTES))).ravel(), return_inverse=True
    )
    captions = [decode_caption(bytes(row)) for row in unique_rows]
    return captions, inverse.reshape(messages.shape[:-1])


def composite_reward(
    cfg: RewardConfig, env_rewards: np.ndarray, r_int: np.ndarray, counts: np.ndarray
) -> np.ndarray:
    episodic = r_int / np.maximum(counts, 1.0) ** cfg.count_exponent
    return (cfg.ext_coeff * env_rewards + cfg.beta * episodic).astype(np.float32)
