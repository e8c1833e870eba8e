"""One rank of ``torchrun --nproc_per_node=K tests/torchrun_worker.py DUMP_DIR TRAIN_ARGS...`` (tests/test_cli.py):
runs train.py's main unchanged and, when its learn() returns, writes what this rank ended with (the PPO state, its
worlds' privileged observations) to DUMP_DIR/rank<R>.pt, so the test can compare the ranks."""

import os
import sys
from pathlib import Path

import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import train  # noqa: E402
from kleiyn_newton import training as tr  # noqa: E402

dump = Path(sys.argv[1])
learn = tr.Runner.learn


def learn_and_dump(self, *args, **kwargs):
    learn(self, *args, **kwargs)
    obs = self.env.get_observations()
    torch.save({"alg": self.alg.save(), "critic_obs": obs["critic"].clone(), "world_size": self.gpu_world_size},
               dump / f"rank{os.environ['RANK']}.pt")


tr.Runner.learn = learn_and_dump
sys.exit(train.main(sys.argv[2:]))
