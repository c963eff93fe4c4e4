#!/usr/bin/env python3
"""What the two eyes see, as an animated GIF (or an MP4): `BinocularEnv.render()`'s frames.

    pip install ./crates/aec-py pillow              # Pillow writes GIFs, imageio[ffmpeg] MP4s
    python examples/python/write_video.py --run runs/paper --out eyes.gif   # the trained agent
    python examples/python/write_video.py --out random.gif                  # random actions

Each frame is the left view, a red/cyan anaglyph of the two eyes (gray where they see the same
thing: the eyes are verged on the stimulus; red and cyan fringes are disparity) and the right
view, with the fine scale's window outlined in yellow and the coarse one's in cyan. With
`--run` the trained agent acts greedily (`greedy_action`, as in `aec test`); without, the
actions are uniformly random. A new interval (texture, distance, motion) starts every
`training.interval` steps. Neither writer is a dependency of `aec`: without the one the output
needs, the script says so and writes nothing.
"""

import argparse
import pathlib
import sys

import numpy as np

import aec


def frame_writer(path: pathlib.Path):
    """`(write, None)` with `write(frames, fps)` for `path`'s format, or `(None, why not)`."""
    if path.suffix.lower() == ".gif":
        try:
            from PIL import Image
        except ImportError:
            return None, "writing a GIF needs Pillow (pip install pillow), which is not installed"

        def write(frames, fps):
            images = [Image.fromarray(f) for f in frames]
            images[0].save(path, save_all=True, append_images=images[1:],
                           duration=round(1000 / fps), loop=0)
        return write, None
    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401 (imageio's video writer)
    except ImportError:
        return None, (f"writing {path.suffix or 'a video'} needs imageio and imageio-ffmpeg "
                      "(pip install 'imageio[ffmpeg]'), which are not installed")

    def write(frames, fps):
        imageio.mimwrite(path, frames, fps=fps)
    return write, None


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", help="a trained run directory: its agent acts (greedy)")
    parser.add_argument("--steps", type=int, default=80)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--fps", type=float, default=10.0)
    parser.add_argument("--scale", type=int, default=1, help="pixels per view pixel")
    parser.add_argument("--out", default="eyes.gif", help=".gif, or .mp4 with imageio")
    args = parser.parse_args(argv)

    out = pathlib.Path(args.out)
    write, missing = frame_writer(out)
    if write is None:
        print(f"write_video.py: skipped, {missing}", file=sys.stderr)
        return 0
    env = aec.BinocularEnv(run=args.run, learn=args.run is None, render_mode="rgb_array")
    env.reset(seed=args.seed)
    env.action_space.seed(args.seed)
    frames = [env.render()]
    truncated = False
    for _ in range(args.steps):
        if truncated:
            env.reset()
            truncated = False
        else:
            action = env.greedy_action() if args.run else env.action_space.sample()
            truncated = env.step(action)[3]
        frames.append(env.render())
    big = [np.repeat(np.repeat(f, args.scale, axis=0), args.scale, axis=1) for f in frames]
    write(big, args.fps)
    print(f"wrote {out}: {len(big)} frames of {big[0].shape[1]} x {big[0].shape[0]} px")
    return 0


if __name__ == "__main__":
    sys.exit(main())
