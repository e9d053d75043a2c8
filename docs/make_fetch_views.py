"""Draw docs/img/fetch_views.png: RGB beside depth for every Fetch id at its defaults."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

import semi_envs  # noqa: F401
from semi_envs.fetch import FETCH_IDS

PATH = Path(__file__).resolve().parent / "img" / "fetch_views.png"


def main(path: Path = PATH) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(FETCH_IDS), figsize=(2.3 * len(FETCH_IDS), 4.8), squeeze=False)
    for j, env_id in enumerate(sorted(FETCH_IDS)):
        env = gym.make(env_id)
        env.reset(seed=0)
        obs, *_ = env.step(np.zeros(env.action_space.shape, np.float32))
        env.close()
        axes[0][j].imshow(obs["rgb"], interpolation="nearest")
        axes[0][j].set_title(env_id.removeprefix("SEMI/").removesuffix("-RGBD-v0"), fontsize=9)
        im = axes[1][j].imshow(obs["depth"][..., 0], cmap="viridis_r", interpolation="nearest")
        fig.colorbar(im, ax=axes[1][j], fraction=0.046, pad=0.03).ax.tick_params(labelsize=6)
        for ax in (axes[0][j], axes[1][j]):
            ax.set_xticks([])
            ax.set_yticks([])
    axes[0][0].set_ylabel("rgb", fontsize=9)
    axes[1][0].set_ylabel("depth (m)", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    print(f"wrote {path}")
    return path


if __name__ == "__main__":
    main()
