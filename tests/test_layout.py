"""The package's layout: which stage may import which."""


def test_outputs_never_import_render():
    # render reads outputs (labels, colours, results); the other way round would be a cycle
    import ast
    from pathlib import Path

    import intrinsym.outputs

    for path in Path(intrinsym.outputs.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                target = "." * node.level + (node.module or "")
                assert "render" not in target, (path.name, target)
            elif isinstance(node, ast.Import):
                assert not any("render" in a.name for a in node.names), path.name


def test_no_stage_tests_the_kind_of_shape_by_its_name():
    # a kind is its class; a stage dispatches on it (docs/decisions.md, "Shape kinds as classes")
    import re
    from pathlib import Path

    import intrinsym

    root = Path(intrinsym.__file__).parent
    found = [f"{p.relative_to(root)}:{k + 1}" for p in root.rglob("*.py") if p.parent.name != "shapes"
             for k, line in enumerate(p.read_text().splitlines())
             if re.search(r"""\.kind\s*(==(?!=)|!=|in\b)|\["kind"\]\s*(==|!=)""", line)]  # not the page's JS (===)
    assert found == [], found


class _PointCloud:
    """A kind no stage knows: points only (what a point cloud will be before it registers its own)."""

    kind = "pointcloud"
    default_samples = 100
    sample_unit = "point"


def test_a_kind_no_stage_knows_gets_a_one_line_error_from_each_stage():
    import pytest

    from intrinsym import InputError
    from intrinsym.distances import distance_options, make_solver, prepared
    from intrinsym.outputs.labels import elements, over_segmentation

    cloud = _PointCloud()
    for call in (lambda: make_solver(cloud, None), lambda: prepared(cloud), lambda: distance_options(cloud),
                 lambda: elements(cloud, None), lambda: over_segmentation(cloud, None, {})):
        with pytest.raises(InputError, match="for shapes of kind 'pointcloud'"):
            call()
    from intrinsym.render.figures import _thumbnail

    with pytest.raises(InputError, match="no figures for shapes of kind 'pointcloud'"):
        _thumbnail(cloud, None, "z")
