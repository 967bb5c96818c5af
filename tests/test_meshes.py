"""Mesh robots in the recordings: MuJoCo's compiled triangles drawn in Foxglove's 3D panel and in
rerun, once per run, at the place MuJoCo puts them; the geoms MuJoCo's viewer hides stay hidden.

The model is written here: a shoulder (actuated) carrying a mesh with a material colour and a
hidden collision capsule, and behind a passive elbow two mesh geoms on one body (one pose per body
and period) and an invisible sphere. The oracles are MuJoCo's own: ``mjv_updateScene`` for what is
shown and in which colour, ``mesh_vert``/``mesh_face`` and the kinematics of a fresh ``MjData`` at the
recorded joint angle for where every triangle corner is.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest
from mcap.reader import make_reader

from etc_mujoco.config import RunConfig, load
from etc_mujoco.plant.geoms import geom_meshes, merged_mesh, visible_geoms
from etc_mujoco.plant.plant import Plant
from etc_mujoco.recording import meshes as recording_meshes

WEDGE = "0 0 0  0.2 0 0  0 0.2 0  0 0 0.3"  # a tetrahedron, faces wound outwards
WEDGE_FACES = "0 2 1  0 1 3  0 3 2  1 2 3"
SLAB = "-0.1 -0.05 -0.02  0.1 -0.05 -0.02  0.1 0.05 -0.02  -0.1 0.05 -0.02  -0.1 -0.05 0.02  0.1 -0.05 0.02  0.1 0.05 0.02  -0.1 0.05 0.02"
SLAB_FACES = "0 2 1  0 3 2  4 5 6  4 6 7  0 1 5  0 5 4  1 2 6  1 6 5  2 3 7  2 7 6  3 0 4  3 4 7"

MODEL = f"""<mujoco model="meshbot">
  <option timestep="0.002"/>
  <asset>
    <material name="blue" rgba="0.1 0.2 0.9 1"/>
    <mesh name="wedge" vertex="{WEDGE}" face="{WEDGE_FACES}"/>
    <mesh name="slab" vertex="{SLAB}" face="{SLAB_FACES}"/>
  </asset>
  <worldbody>
    <body name="base" pos="0 0 1">
      <geom name="plinth" type="box" size="0.1 0.1 0.05" rgba="0.4 0.4 0.4 1" contype="0" conaffinity="0"/>
      <body name="upper">
        <joint name="shoulder" axis="0 1 0" damping="0.5"/>
        <geom name="upper_mesh" type="mesh" mesh="wedge" material="blue" mass="1" contype="0" conaffinity="0"/>
        <geom name="upper_col" type="capsule" fromto="0 0 0 0 0 -0.5" size="0.03" group="3" mass="0.1"
              contype="0" conaffinity="0"/>
        <body name="lower" pos="0 0 -0.5">
          <joint name="elbow" axis="0 1 0" damping="0.5"/>
          <geom name="lower_a" type="mesh" mesh="wedge" pos="0 0 -0.2" rgba="1 0 0 1" mass="0.5"
                contype="0" conaffinity="0"/>
          <geom name="lower_b" type="mesh" mesh="slab" pos="0.1 0 -0.3" euler="0 30 0" rgba="0 1 0 1" mass="0.2"
                contype="0" conaffinity="0"/>
          <geom name="ghost" type="sphere" size="0.05" rgba="1 1 1 0" mass="0.01" contype="0" conaffinity="0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator><motor joint="shoulder" ctrlrange="-20 20"/></actuator>
</mujoco>
"""
MESH_GEOMS = ("upper_mesh", "lower_a", "lower_b")


@pytest.fixture(scope="module")
def model_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("meshbot") / "meshbot.xml"
    path.write_text(MODEL)
    return path


def _cfg(model_file: Path, **over: Any) -> RunConfig:
    base = {
        "scene.model": str(model_file),
        "scene.n_followers": 2,
        "scene.theta0": [0.3, -0.2],
        "graph.kind": "chain",
        "sim.duration": 0.1,
    }
    return load(preset="generic", overrides={**base, **over})


def test_visible_geoms_and_colours_are_mujocos(model_file: Path) -> None:
    """The geoms recorded are those ``mjv_updateScene`` draws with a default ``MjvOption`` (no group
    3 collision geom, no alpha-0 geom), in its colours (a material's when the rgba is the default)."""
    m = mujoco.MjModel.from_xml_path(str(model_file))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    scn = mujoco.MjvScene(m, maxgeom=100)
    opt, cam, pert = mujoco.MjvOption(), mujoco.MjvCamera(), mujoco.MjvPerturb()
    mujoco.mjv_updateScene(m, d, opt, pert, cam, mujoco.mjtCatBit.mjCAT_ALL, scn)
    shown = {
        scn.geoms[i].objid: tuple(float(c) for c in scn.geoms[i].rgba)
        for i in range(scn.ngeom)
        if scn.geoms[i].objtype == mujoco.mjtObj.mjOBJ_GEOM
    }
    ids, infos = visible_geoms(m, np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "shoulder")]))
    assert {g.name for g in infos} == {"plinth", *MESH_GEOMS}
    assert dict(zip(ids.tolist(), (g.rgba for g in infos))) == shown
    upper = next(g for g in infos if g.name == "upper_mesh")
    assert upper.rgba == pytest.approx((0.1, 0.2, 0.9, 1.0)) and upper.type == "mesh"


def test_mesh_data_are_the_compiled_triangles_shared_once(model_file: Path) -> None:
    """Every triangle corner of a geom's MeshData is MuJoCo's (``mesh_vert[mesh_face]``); repeated
    positions are merged; the two geoms of one mesh, and the two followers' copies, share it."""
    plant = Plant(_cfg(model_file), np.random.default_rng(0))
    m = plant.model
    meshes = plant.geom_meshes()
    names = [g.name for g in plant.geoms]
    assert len(meshes) == len(names) and meshes[names.index("f1/plinth")] is None
    for k, g in enumerate(plant.geoms):
        if g.type != "mesh":
            continue
        mid = int(m.geom_dataid[plant.geom_ids[k]])
        f0, nf = m.mesh_faceadr[mid], m.mesh_facenum[mid]
        v0, nv = m.mesh_vertadr[mid], m.mesh_vertnum[mid]
        want = m.mesh_vert[v0 : v0 + nv][m.mesh_face[f0 : f0 + nf]]
        np.testing.assert_array_equal(meshes[k].vertices[meshes[k].faces], want)
    by = dict(zip(names, meshes))
    assert by["f1/upper_mesh"] is by["f1/lower_a"] is by["f2/lower_a"]  # one wedge, converted once
    assert by["f1/lower_b"] is by["f2/lower_b"] and by["f1/lower_b"] is not by["f1/lower_a"]
    # merging repeats: a square of two triangles given as six corners has four vertices
    corners = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=np.float32)
    merged = merged_mesh("square", corners, np.arange(len(corners), dtype=np.int32).reshape(-1, 3))
    assert merged.vertices.shape == (4, 3)
    np.testing.assert_array_equal(merged.vertices[merged.faces].reshape(-1, 3), corners)
    paper = Plant(RunConfig().with_overrides({"sim.duration": 0.1}), np.random.default_rng(0))
    assert geom_meshes(paper.model, paper.geom_ids) == ()  # no mesh: the paper's recordings unchanged


# -- the recordings, read back ---------------------------------------------------------------------
@pytest.fixture(scope="module")
def mesh_run(model_file: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    from etc_mujoco.sim import run

    return run(_cfg(model_file, **{"record.encoder": "inline"}), out=tmp_path_factory.mktemp("run")).run_dir


def _world_corners(model_file: Path, y0: list[float]) -> dict[str, np.ndarray]:
    """MuJoCo's world positions of every triangle corner of each mesh geom, ``(F, 3, 3)``, with the
    followers' joints at ``y0`` and every other joint at the reference configuration."""
    plant = Plant(_cfg(model_file), np.random.default_rng(0))
    m, d = plant.model, mujoco.MjData(plant.model)
    d.qpos[plant.index.qpos_adr] = y0
    mujoco.mj_kinematics(m, d)
    out = {}
    for g in range(m.ngeom):
        if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH:
            continue
        mid = m.geom_dataid[g]
        v = m.mesh_vert[m.mesh_vertadr[mid] : m.mesh_vertadr[mid] + m.mesh_vertnum[mid]].astype(float)
        f = m.mesh_face[m.mesh_faceadr[mid] : m.mesh_faceadr[mid] + m.mesh_facenum[mid]]
        world = d.geom_xpos[g] + v @ d.geom_xmat[g].reshape(3, 3).T
        out[mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)] = world[f]
    return out


def _first_angles(run_dir: Path) -> list[float]:
    """The followers' y at t = 0, from the run's own /follower/<i>/state."""
    from etc_mujoco.recording.mcap_recorder import read_mcap_recovering

    y0 = {
        int(topic.split("/")[2]): msg["y"]
        for topic, ns, msg in read_mcap_recovering(run_dir / "run.mcap")
        if topic.endswith("/state") and ns == 0
    }
    return [y0[1], y0[2]]


def _quat_mat(x: float, y: float, z: float, w: float) -> np.ndarray:
    q = np.array([w, x, y, z], dtype=float)
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, q / np.linalg.norm(q))
    return mat.reshape(3, 3)


def test_foxglove_scene_draws_each_mesh_where_mujoco_puts_it(mesh_run: Path, model_file: Path) -> None:
    from mcap_protobuf.decoder import DecoderFactory

    with open(mesh_run / "run.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        decoded: dict[str, list[Any]] = {"/scene": [], "/tf": []}
        for _, ch, _, d in reader.iter_decoded_messages(topics=list(decoded)):
            decoded[ch.topic].append(d)
    (scene,) = decoded["/scene"]
    y0 = _first_angles(mesh_run)
    frames: dict[str, tuple[str, np.ndarray, np.ndarray]] = {}
    for t in decoded["/tf"][0].transforms:  # the first period's frames
        r = t.rotation
        frames[t.child_frame_id] = (
            t.parent_frame_id,
            np.array([t.translation.x, t.translation.y, t.translation.z]),
            _quat_mat(r.x, r.y, r.z, r.w),
        )

    def to_world(frame: str, p: np.ndarray) -> np.ndarray:
        while frame != "world":
            frame, t, rot = frames[frame]
            p = t + p @ rot.T
        return p

    want = _world_corners(model_file, y0)
    ents = {e.id: e for e in scene.entities}
    for i in (1, 2):
        for name in MESH_GEOMS:
            e = ents[f"geom/f{i}/{name}"]
            (tri,) = e.triangles
            pts = np.array([[p.x, p.y, p.z] for p in tri.points])
            assert len(tri.indices) == 3 * len(want[f"f{i}/{name}"])  # every triangle, indexed
            o = tri.pose.orientation
            local = tri.pose.position
            corners = (
                np.array([local.x, local.y, local.z]) + pts[np.array(tri.indices)] @ _quat_mat(o.x, o.y, o.z, o.w).T
            )
            got = to_world(e.frame_id, corners).reshape(-1, 3, 3)
            np.testing.assert_allclose(got, want[f"f{i}/{name}"], atol=1e-6)
        # one frame per moving body: lower_b is drawn in lower_a's frame, which /tf carries
        assert ents[f"geom/f{i}/lower_b"].frame_id == f"geom/f{i}/lower_a" and f"geom/f{i}/lower_b" not in frames
        assert ents[f"geom/f{i}/upper_mesh"].frame_id == f"follower{i}/joint"
    assert not any("upper_col" in k or "ghost" in k for k in ents)
    blue = ents["geom/f1/upper_mesh"].triangles[0].color
    assert (blue.r, blue.g, blue.b) == pytest.approx((0.1, 0.2, 0.9))


def test_rerun_draws_each_mesh_where_mujoco_puts_it(mesh_run: Path, model_file: Path) -> None:
    import rerun as rr

    want = _world_corners(model_file, _first_angles(mesh_run))
    static: dict[str, dict[str, Any]] = {}
    poses: dict[str, list[tuple[float, Any]]] = {}
    for chunk in rr.chunk.RrdReader(mesh_run / "run.rrd").stream():
        rb = chunk.to_record_batch()
        cols = {n: rb.column(n).to_pylist() for n in rb.schema.names}
        if chunk.is_static:
            static.setdefault(chunk.entity_path, {}).update({n: v[-1] for n, v in cols.items()})
        elif "Transform3D:translation" in cols:
            t = rb.column("sim_time").to_numpy().astype("timedelta64[ns]").astype(np.int64)
            poses.setdefault(chunk.entity_path, []).extend(
                zip(
                    t.tolist(),
                    zip(
                        cols["Transform3D:translation"],
                        cols.get("Transform3D:quaternion", [None] * len(t)),
                        cols.get("Transform3D:mat3x3", [None] * len(t)),
                    ),
                )
            )

    def pose_at0(ent: str) -> tuple[np.ndarray, np.ndarray]:
        _, (tr, q, mat) = min(poses[ent], key=lambda x: x[0])  # each a batch of one
        if q is not None and q[0] is not None:
            return np.asarray(tr[0], dtype=float), _quat_mat(*q[0])
        return np.asarray(tr[0], dtype=float), np.asarray(mat[0], dtype=float).reshape(3, 3).T  # column-major

    for i in (1, 2):
        a = f"/world/followers/{i}/f{i}\\/lower_a"
        entities = {
            "upper_mesh": [f"/world/followers/{i}/f{i}\\/upper_mesh"],
            "lower_a": [a],
            "lower_b": [a, f"{a}/f{i}\\/lower_b"],
        }
        for name, chain in entities.items():
            s = static[chain[-1]]
            v = np.asarray(s["Mesh3D:vertex_positions"], dtype=float)
            f = np.asarray(s["Mesh3D:triangle_indices"], dtype=int)
            assert len(f) == len(want[f"f{i}/{name}"]) and len(s["Mesh3D:vertex_normals"]) == len(v)
            p = v[f].reshape(-1, 3)
            for ent in reversed(chain):
                t, rot = pose_at0(ent)
                p = t + p @ rot.T
            np.testing.assert_allclose(p.reshape(-1, 3, 3), want[f"f{i}/{name}"], atol=1e-5)
        assert len(poses[a]) == round(0.1 / 0.01)  # lower_a (the anchor) moves: one pose per period
        assert len(poses[f"{a}/f{i}\\/lower_b"]) == 1  # rigid below its anchor: one relative pose
    assert not any("upper_col" in e or "ghost" in e for e in static)


def test_meshes_beyond_the_budget_are_bounding_boxes(model_file: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A file holds at most MESH_TRIANGLES triangles, the first geoms' first: beyond it a mesh is the
    box of its vertices' extent."""
    from etc_mujoco.recording.foxglove_scene import Scene3D
    from etc_mujoco.records import RunMeta

    plant = Plant(_cfg(model_file), np.random.default_rng(0))
    meta = RunMeta(
        "",
        "",
        {},
        2,
        2,
        (),
        0.01,
        0.1,
        "hinge",
        plant.geoms,
        np.zeros((2, 2)),
        np.ones(2),
        extra=plant.drawing_extra(),
        meshes=plant.geom_meshes(),
    )
    assert recording_meshes.within_budget([4, 4, 12, 4, 4, 12], 19) == [True, True, False, False, False, False]
    monkeypatch.setattr(recording_meshes, "MESH_TRIANGLES", 10)
    drawn = recording_meshes.drawn_as_triangles(meta, 10)
    assert [g.name for g, d in zip(meta.geoms, drawn) if d] == ["f1/upper_mesh", "f1/lower_a"]
    scene = Scene3D(meta)
    xpos, xmat = plant.geom_poses()
    scene.transforms(0, np.zeros(2), 0.0, xpos, xmat)
    ents = {e.id: e for e in _decode_scene(scene.scene(0)).entities}
    assert len(ents["geom/f1/lower_a"].triangles) == 1 and len(ents["geom/f2/upper_mesh"].cubes) == 1
    box = ents["geom/f1/lower_b"]
    assert not box.triangles and len(box.cubes) == 1
    size = box.cubes[0].size
    slab = np.array([float(x) for x in SLAB.split()]).reshape(-1, 3)
    assert sorted((size.x, size.y, size.z)) == pytest.approx(sorted(slab.max(0) - slab.min(0)), abs=1e-6)


def _decode_scene(update: Any) -> Any:
    """A ``foxglove.messages.SceneUpdate`` decoded with mcap_protobuf from its own schema."""
    from foxglove.messages import SceneUpdate
    from mcap.records import Schema
    from mcap_protobuf.decoder import DecoderFactory

    s = SceneUpdate.get_schema()
    decode = DecoderFactory().decoder_for("protobuf", Schema(id=1, name=s.name, encoding=s.encoding, data=s.data))
    assert decode is not None
    return decode(update.encode())


def test_packed_rerun_tree_writes_each_mesh_kind_once(model_file: Path, tmp_path: Path) -> None:
    """Above PACK_ABOVE followers rerun draws one entity per geom kind at N instance poses: each of
    the three mesh kinds is one Mesh3D, whatever N; /scene still has every follower's triangles."""
    import rerun as rr
    from mcap_protobuf.decoder import DecoderFactory

    from etc_mujoco.sim import run

    cfg = _cfg(model_file, **{"scene.n_followers": 13, "scene.theta0": [0.1], "sim.duration": 0.03})
    d = run(cfg.with_overrides({"record.encoder": "inline"}), out=tmp_path).run_dir
    meshes = {}
    for chunk in rr.chunk.RrdReader(d / "run.rrd").stream():
        names = chunk.to_record_batch().schema.names
        if chunk.is_static and "Mesh3D:triangle_indices" in names:
            meshes[chunk.entity_path] = len(chunk.to_record_batch().column("Mesh3D:triangle_indices").to_pylist()[0])
    assert meshes == {"/world/arms/upper_mesh": 4, "/world/arms/lower_a": 4, "/world/arms/lower_b": 12}
    with open(d / "run.mcap", "rb") as f:
        (scene,) = [
            m
            for _, _, _, m in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=["/scene"]
            )
        ]
    assert sum(len(e.triangles) for e in scene.entities) == 13 * 3
