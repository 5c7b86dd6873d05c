"""``lndf transfer``: transfer a task's demos to one mesh and check the result in physics."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from lndf.objects import Units, UpAxis
from lndf.tasks import DEFAULT_METHOD, MethodName, TaskName


@dataclass
class Transfer:
    """Predict the grasp (and placement) of a task on one mesh, test them in simulation, and
    write a picture of the cloud with the predicted gripper and placement."""

    task: TaskName
    """Task whose demos are transferred."""
    mesh: Path
    """The new object (obj/stl/ply/glb/off); imported like any user mesh (units, up axis, repair)."""
    units: Units = "auto"
    """Units of the mesh file; "auto" guesses from its size (m, cm or mm)."""
    up: UpAxis = "auto"
    """The mesh file's up axis; "auto" looks for the flat base and the axis of symmetry (the
    output's "import" says which axis was used and why)."""
    demos: Path | None = None
    """Demos (a LeRobot dataset); default: the task's oracle demos."""
    method: MethodName = DEFAULT_METHOD
    """Transfer method."""
    checkpoint: Path | None = None
    """Network checkpoint; default: the shipped one."""
    out: Path = Path("transfer.png")
    """Picture of the observed cloud, the predicted gripper and the placed object."""
    seed: int = 0
    """Optimiser seed."""
    clearance: bool = True
    """Collision-aware transfer: the search avoids putting the gripper into the observed cloud
    or the table and the object into the fixture, and a pose still in collision is moved the
    shortest distance out of it (False: use the poses as the method predicts them)."""

    def run(self) -> int:
        # lazy: the library loads when the command runs, so `lndf --help` stays light
        import numpy as np
        import torch

        from lndf import _cpu
        from lndf.objects import ImportOptions, import_mesh, require_watertight
        from lndf.sim import DEFAULT_FOCUS_WORLD, grasp_check, place_check, reference_cameras
        from lndf.sim import Scene, SceneConfig, SimObject
        from lndf.tasks import get_task
        from lndf.transfer import ClearanceConfig, Transferer, WORKER_TORCH_THREADS, load_task_demos

        torch.set_num_threads(WORKER_TORCH_THREADS)  # as an evaluation worker: the same bits on any CPU
        task = get_task(self.task)
        mesh, report = import_mesh(self.mesh, ImportOptions(units=self.units, up=self.up))
        require_watertight(mesh, str(self.mesh))
        model = None
        if self.method != "geom":
            from lndf.model import load_model

            model = load_model(self.checkpoint, kind=self.method)
        transferer = Transferer(self.task, load_task_demos(self.task, self.demos), self.method, model, seed=self.seed,
                                clearance=ClearanceConfig(enabled=self.clearance))
        scene = Scene(SimObject.from_mesh(mesh, self.mesh.stem), SceneConfig(fixture=task.fixture))
        T_world_obj = np.eye(4)
        scene.reset(T_world_obj)
        cloud = scene.object_cloud(reference_cameras(DEFAULT_FOCUS_WORLD))
        grasp = transferer.grasp(cloud)
        g = grasp_check(scene, T_world_obj, grasp.T_world_tcp)
        result = {"mesh": str(self.mesh), "import": report.to_json(), "cloud_points": len(cloud),
                  "cpu_code_path": _cpu.code_path(WORKER_TORCH_THREADS),
                  "grasp": {"T_world_tcp": grasp.T_world_tcp.round(4).tolist(), "energy": grasp.energy,
                            "seconds": round(grasp.seconds, 2), "success": g.success, "reason": g.reason}}
        if grasp.clearance is not None:
            result["grasp"]["clearance"] = grasp.clearance.to_dict()
        T_place = None
        if task.has_place:
            place = transferer.place(cloud)
            T_place = place.T_world_motion @ T_world_obj
            p = place_check(scene, T_place)
            result["place"] = {"T_world_obj": T_place.round(4).tolist(), "energy": place.energy,
                               "seconds": round(place.seconds, 2), "success": p.success, "reason": p.reason}
            if place.clearance is not None:
                result["place"]["clearance"] = place.clearance.to_dict()
        scene.close()
        _picture(self.out, cloud, grasp.T_world_tcp, mesh, T_place, transferer)
        print(json.dumps(result, indent=1))
        print(f"picture: {self.out}")
        return 0


def _picture(path: Path, cloud, T_world_tcp, mesh, T_place, transferer) -> None:
    # lazy: the library loads when the command runs, so `lndf --help` stays light
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from lndf.geometry import transform_points

    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    pts = cloud[:: max(1, len(cloud) // 3000)]
    ax.scatter(*pts.T, s=1, c="0.4", label="observed cloud")
    q = transform_points(T_world_tcp, transferer.sets["grasp"].points[::4])
    ax.scatter(*q.T, s=2, c="tab:blue", alpha=0.4, label="gripper query points")
    for k, c in enumerate(("r", "g", "b")):
        ax.plot(*np.stack([T_world_tcp[:3, 3], T_world_tcp[:3, 3] + 0.05 * T_world_tcp[:3, k]]).T, c=c, lw=2)
    if T_place is not None:
        placed = transform_points(T_place, mesh.sample(1500, seed=0))
        ax.scatter(*placed.T, s=1, c="tab:orange", alpha=0.5, label="object at the placement")
    allp = np.vstack([pts, q] + ([placed] if T_place is not None else []))
    centre, half = allp.mean(0), (allp.max(0) - allp.min(0)).max() / 2 + 0.02
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.legend(loc="upper left", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
