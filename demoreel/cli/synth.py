"""``demoreel synth``: a synthetic Kinect v2 take of one of the thesis's demonstrations."""

from __future__ import annotations

from pathlib import Path

import click

from demoreel.cli.options import Bounded, echo_json


@click.command("synth")
@click.argument("demo", type=click.Choice(["pick-place", "pour"]))
@click.option(
    "-o", "--out", type=click.Path(dir_okay=False, path_type=Path), required=True, help="the take to write (TAKE.mcap)"
)
@click.option(
    "--seed",
    type=Bounded(0, 2**32 - 1, kind=int),
    default=0,
    show_default=True,
    help="body placement, motion perturbation and noise; same seed, same bytes",
)
@click.option(
    "--noise",
    type=click.Choice(["none", "kinect"]),
    default="kinect",
    show_default=True,
    help="kinect: jitter, spikes, thumb errors, bad-hand bursts, stamp jitter, drops",
)
@click.option(
    "--duration",
    "duration_s",
    type=Bounded(0, 7200, lo_open=True),
    default=None,
    help="rescale the demonstration to this many seconds, at most 2 hours (default: its own, ~10-13 s)",
)
@click.option("--json", "as_json", is_flag=True, help="print what was written as JSON")
def synth(demo: str, out: Path, seed: int, noise: str, duration_s: float | None, as_json: bool) -> None:
    """Write a synthetic Kinect v2 take of DEMO (pick-place or pour) with ground truth."""
    from demoreel.recorder.synthetic import synthesize
    from demoreel.schemas.outputs import TAKE, check_output

    check_output(out, TAKE)
    st = synthesize(demo, seed=seed, noise=noise, duration_s=duration_s)
    path = st.write(out)
    span = (st.frames.stamp_ns[-1] - st.frames.stamp_ns[0]) / 1e9
    ev = st.generator["events"]
    if as_json:
        events = {
            "spikes": len(ev["spikes_s"]),
            "bad_hand_bursts": len(ev["bursts_s"]),
            "thumb_collapse_frames": ev["thumb_collapse_frames"],
            "dropped_frames": ev["dropped_frames"],
        }
        doc = {"take": str(path), "demo": demo, "frames": len(st.frames), "duration_s": span, "seed": seed}
        echo_json({**doc, "noise": noise, "noise_events": events if noise == "kinect" else None})
        return
    extra = ""
    if noise == "kinect":
        extra = (
            f"; noise: {len(ev['spikes_s'])} spikes, {len(ev['bursts_s'])} bad-hand bursts, "
            f"{ev['thumb_collapse_frames']} thumb-collapse frames, {ev['dropped_frames']} dropped"
        )
    click.echo(f"{path}: {demo}, {len(st.frames)} frames, {span:.2f} s, seed {seed}{extra}")
