"""The key space: liveliness keys, parsing them, moving a key to another prefix."""

from __future__ import annotations

from shared.keys import ANY_PREFIX, Keys


def test_liveliness_keys() -> None:
    keys = Keys("lab")
    assert keys.alive("gateway", "d1") == "lab/alive/gateway/d1"
    assert keys.alive("mocap") == "lab/alive/mocap/*"
    assert keys.alive_all() == "lab/alive/**"
    assert keys.alive_under("sim/*") == "lab/alive/sim/*"


def test_parse_alive_gives_role_and_id_under_its_own_prefix_only() -> None:
    keys = Keys("lab")
    assert keys.parse_alive("lab/alive/gateway/d1") == ("gateway", "d1")
    assert keys.parse_alive("lab/alive/record/host/x") == ("record", "host/x")
    assert keys.parse_alive("lab/alive/router") is None  # no id
    assert keys.parse_alive("other/alive/gateway/d1") is None
    assert keys.parse_alive("lab/drones/d1/cmd") is None
    assert keys.parse_alive("lab-b/alive/gateway/d1") is None


def test_relative_and_moved() -> None:
    a, b = Keys("lab-a"), Keys("lab-b")
    assert a.relative(a.command("d1")) == "drones/d1/cmd"
    assert a.relative("lab-ab/drones/d1/cmd") is None
    assert a.moved(a.command("d1"), b) == b.command("d1")
    assert a.moved("elsewhere/drones/d1/cmd", b) == "elsewhere/drones/d1/cmd"
    assert a.moved(a.command("d1"), a) == a.command("d1")


def test_any_prefix_patterns() -> None:
    assert ANY_PREFIX.body_pose("*") == "**/bodies/*/pose"
    assert ANY_PREFIX.mocap_frame() == "**/mocap/frame"
    assert ANY_PREFIX.formation("*") == "**/formations/*"


def test_subject_names_the_drone_or_body_of_a_key() -> None:
    keys = Keys("lab")
    assert keys.subject(keys.command("d7"), "drones") == "d7"
    assert keys.subject(keys.formation_status("d7"), "drones") == "d7"
    assert keys.subject(keys.body_pose("pointer"), "bodies") == "pointer"
    assert keys.subject(keys.body_pose("pointer"), "drones") is None
    assert keys.subject("other/drones/d7/cmd", "drones") is None
    assert keys.subject(keys.mocap_frame(), "mocap") == "frame"


def test_every_key_but_the_body_poses_is_matched_once() -> None:
    """What the recorder hears by default: each key of Keys (and a lab's own short key)
    by exactly one expression, so no sample comes twice; a body's pose by none."""
    import inspect

    import zenoh

    from shared.keys import FAMILIES

    keys = Keys("lab")
    exprs = [zenoh.KeyExpr(e) for e in keys.all_but_body_poses()]
    named = {
        name: getattr(keys, name)()
        for name, fn in inspect.getmembers(Keys, inspect.isfunction)
        if not name.startswith("_")
        and all(
            p.default is not p.empty or p.name == "self"
            for p in inspect.signature(fn).parameters.values()
        )
        and name not in ("all", "all_but_body_poses", "alive_all")
    }
    for name, key in named.items():
        family = str(keys.relative(key)).split("/")[0]
        assert family in FAMILIES, (name, key)
        concrete = key.replace("*", "x")
        hits = [e for e in exprs if e.intersects(zenoh.KeyExpr(concrete))]
        assert len(hits) == (0 if name == "body_pose" else 1), (name, concrete, hits)
    for other in ("lab/lab/notes", "lab/x", "lab/drones/d1/formation/status"):
        assert sum(e.intersects(zenoh.KeyExpr(other)) for e in exprs) == 1, other
