"""docs/bad_inputs.md and the tests of bad input agree: every row has its test, every such test its row."""

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# the tests whose parameters are kinds of bad input (each parameter one row of the table)
BAD_INPUT_TESTS = ("test_bad_input_is_one_line_status_2_no_output", "test_bad_options", "test_bad_output_paths",
                   "test_bad_result_folders_and_sizes", "test_method_on_a_region_is_refused",
                   "test_bad_parameters_are_one_line_errors", "test_bad_api_parameters", "test_unknown_parameter",
                   "test_unknown_shape_kind",
                   "test_a_crash_of_the_exact_geodesic_code_is_a_one_line_error", "test_bad_mesh_preprocessing",
                   "test_bad_prepare_options", "test_bad_transfer", "test_bad_warmup_options",
                   "test_bad_segment_options", "test_bad_distances_to_detect_on_distances",
                   "test_batch_bad_options_one_line", "test_batch_bad_inputs_one_line",
                   "test_detect_many_checks_its_arguments_before_any_task")


def test_every_bad_input_row_has_its_test_and_back():
    table = (ROOT / "docs" / "bad_inputs.md").read_text()
    rows = re.findall(r"^\| (\d+) \| .* \| `(test_\w+\.py::[^`]+)` \|$", table, re.MULTILINE)
    assert [int(k) for k, _ in rows] == list(range(1, len(rows) + 1)) and len(rows) >= 40
    listed = {node for _, node in rows}
    assert len(listed) == len(rows)  # no test twice
    collected = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider",
                                "tests/test_cli.py", "tests/test_detect.py", "tests/test_prepare.py", "tests/test_maps.py", "tests/test_batch.py"], cwd=ROOT, capture_output=True,
                               text=True, check=True).stdout.splitlines()
    nodes = {c.removeprefix("tests/") for c in collected if "::" in c}
    assert listed <= nodes, sorted(listed - nodes)
    bad = {n for n in nodes if n.split("::")[1].split("[")[0] in BAD_INPUT_TESTS}
    assert bad <= listed, sorted(bad - listed)
