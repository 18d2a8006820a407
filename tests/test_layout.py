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
