"""``lndf dataset ...`` commands: export demos to a LeRobot dataset, inspect it, publish it."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal, Union

import tyro

from lndf.evaluation import BackendConfig, GenerateConfig


@dataclass
class Export:
    """Re-export a demo dataset: another repo id, rendered RGB (and depth) video, or appended to
    another dataset."""

    demos: Path
    """A LeRobot dataset of lndf demos (from the studio, `lndf demos oracle` or `lndf dataset generate`)."""
    out: Path
    """Output dataset folder (must not exist unless --overwrite)."""
    repo_id: str = "local/lndf_demos"
    """Dataset id USER/NAME recorded in the dataset (and used by 'push' unless it names another)."""
    cameras: tuple[str, ...] = ("all",)
    """Cameras to re-render as RGB video observation.images.<name>: 'all' (the four scene cameras
    and the wrist camera on the gripper) or names (cam_yaw020 cam_yaw160 cam_yaw210 cam_yaw330 wrist)."""
    video: bool = True
    """Store camera video; --no-video writes states, actions and object poses only (fast, small)."""
    image_size: tuple[int, int] = (320, 240)
    """Rendered image width and height (pixels)."""
    video_codec: Literal["h264", "hevc", "libsvtav1"] = "h264"
    """Video codec (a software encoder; never 'auto', which picks a GPU encoder)."""
    depth: bool = False
    """Also store metric depth video observation.depth.<name> for the rendered cameras."""
    rotation: Literal["quat", "rot6d"] = "quat"
    """Orientations in observation.state, observation.environment_state and action: sign-continuous
    quaternions (w x y z) or the continuous 6-D representation (the rotation matrix's first two columns)."""
    overwrite: bool = False
    """Replace an existing output folder (only after the new dataset is complete)."""
    append: bool = False
    """Add the demos as new episodes to the existing dataset at --out (same cameras and codec)."""

    def run(self) -> int:
        # lazy: the library loads when the command runs, so `lndf --help` stays light
        from lndf.dataset import append_demos, export_demos, load_demos

        demos = load_demos(self.demos)
        frames = sum(len(d.trajectory) for d in demos)
        if self.append:
            append_demos(self.out, demos)
            print(f"appended {len(demos)} episodes ({frames} frames) to {self.out}")
            return 0
        cameras = list(self.cameras) if self.video else []
        out = export_demos(demos, self.out, repo_id=self.repo_id, cameras=cameras, image_size=self.image_size,
                           video_codec=self.video_codec, depth=self.depth, rotation=self.rotation,
                           overwrite=self.overwrite)
        print(f"wrote {len(demos)} episodes ({frames} frames) to {out}")
        return 0


@dataclass
class Info:
    """Summarise a LeRobot dataset folder (episodes, frames, features, objects, success)."""

    folder: tyro.conf.Positional[Path]
    """Dataset folder."""
    json_output: bool = False
    """Print the summary as JSON."""

    def run(self) -> int:
        # lazy: the library loads when the command runs, so `lndf --help` stays light
        from lndf.dataset import dataset_info

        info = dataset_info(self.folder)
        if self.json_output:
            print(json.dumps(info, indent=1))
            return 0
        print(f"{info['path']}: LeRobot {info['codebase_version']}, {info['episodes']} episodes, {info['frames']} "
              f"frames @ {info['fps']} fps, {info['size_mb']} MB")
        if info["lndf"]:
            print(f"  lndf demos ({info['format']}): tasks {info['task_names']}, objects {info['object_classes']} "
                  f"({info['objects']} distinct), {info['successful_episodes']} successful episodes")
        else:
            print("  not an lndf demo dataset (no lndf side table)")
        print(f"  cameras: {', '.join(info['cameras']) or 'none'}")
        for k, v in info["features"].items():
            print(f"  {k:32s} {v}")
        return 0


@dataclass
class Push:
    """Publish a dataset folder to the Hugging Face Hub (token from HF_TOKEN, Hub from HF_ENDPOINT)."""

    folder: tyro.conf.Positional[Path]
    """Dataset folder."""
    repo_id: str
    """Dataset repo USER/NAME (created if needed)."""
    private: bool = False
    """Create the repo private."""
    branch: str | None = None
    """Push to this branch (created from main if needed); default main."""

    def run(self) -> int:
        # lazy: the library loads when the command runs, so `lndf --help` stays light
        from lndf.dataset import push_dataset

        url = push_dataset(self.folder, self.repo_id, private=self.private, branch=self.branch)
        print(f"pushed {self.folder} to {url}" + (f" (branch {self.branch})" if self.branch else ""))
        return 0


@dataclass
class Download:
    """Download a dataset from the Hugging Face Hub into a new folder."""

    repo_id: tyro.conf.Positional[str]
    """Dataset repo USER/NAME."""
    out: Path
    """Output folder (must not exist)."""
    revision: str | None = None
    """Branch, tag or commit; default: the v3.0 tag."""

    def run(self) -> int:
        # lazy: the library loads when the command runs, so `lndf --help` stays light
        from lndf.dataset import download_dataset

        out = download_dataset(self.repo_id, self.out, revision=self.revision)
        print(f"downloaded {self.repo_id} to {out}")
        return 0


@dataclass
class Delete:
    """Write a copy of a dataset without some episodes (lerobot's delete_episodes + the side table)."""

    folder: tyro.conf.Positional[Path]
    """Dataset folder (left as it is)."""
    episodes: tuple[int, ...]
    """Episode indices to leave out."""
    out: Path
    """Output folder (must not exist)."""

    def run(self) -> int:
        # lazy: the library loads when the command runs, so `lndf --help` stays light
        from lndf.dataset import delete_episodes

        out = delete_episodes(self.folder, list(self.episodes), self.out)
        print(f"wrote {out} without episodes {', '.join(map(str, self.episodes))}")
        return 0


@dataclass
class Attach:
    """Carry the lndf side table over to a dataset rebuilt by lerobot's edit tools."""

    folder: tyro.conf.Positional[Path]
    """Dataset written by lerobot-edit-dataset (delete_episodes, split, merge)."""
    source: tuple[Path, ...]
    """The dataset(s) it was made from."""

    def run(self) -> int:
        # lazy: the library loads when the command runs, so `lndf --help` stays light
        from lndf.dataset import attach_side_table

        n = attach_side_table(self.folder, list(self.source))
        print(f"attached the side table of {n} episodes to {self.folder}")
        return 0


@dataclass
class Generate:
    """Multiply a task's demos: transfer them to N new objects, keep the episodes whose
    synthesised trajectory succeeds in physics, write them as one LeRobot dataset, report the yield."""

    config: Annotated[GenerateConfig, tyro.conf.OmitArgPrefixes]
    run_on: Annotated[BackendConfig, tyro.conf.OmitArgPrefixes] = field(default_factory=BackendConfig)

    def run(self) -> int:
        self.config.validate()  # before the library loads and a cluster starts
        self.run_on.validate()
        # lazy: generation loads the simulator and the networks; `lndf --help` must not
        from lndf.evaluation import generate_dataset, open_backend

        with open_backend(self.run_on.backend, self.run_on.address) as backend:
            report = generate_dataset(self.config, backend=backend)
        print(f"kept {report.kept} of {report.attempts} transferred episodes (yield {report.yield_fraction:.0%}); "
              f"outcomes: {report.reasons}")
        print(f"dataset: {report.path}" if report.path else "no successful episode: nothing written")
        return 0 if report.kept else 1


DatasetCommand = Union[
    Annotated[Generate, tyro.conf.subcommand("generate")],
    Annotated[Export, tyro.conf.subcommand("export")],
    Annotated[Info, tyro.conf.subcommand("info")],
    Annotated[Push, tyro.conf.subcommand("push")],
    Annotated[Download, tyro.conf.subcommand("download")],
    Annotated[Delete, tyro.conf.subcommand("delete")],
    Annotated[Attach, tyro.conf.subcommand("attach")],
]
