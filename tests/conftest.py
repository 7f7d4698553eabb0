"""Shared fixtures, and ``--cloth-jitter``, which emulates another CPU."""

import pytest
import torch

from fcvp_rl.envs.cloth import ClothSolver
from fcvp_rl.reporting.files import FILES


def pytest_addoption(parser):
    parser.addoption(
        "--cloth-jitter",
        type=int,
        default=None,
        metavar="SEED",
        help="emulate another CPU: nudge every initial cloth state (ClothSolver.init_state, "
        "so every settled garment and every solver scene) by about 1e-7 m, in a pattern "
        "set by SEED. The cloth is chaotic: this is the size of the difference that other "
        "BLAS kernels or another -march make, and it grows into another episode.",
    )


@pytest.fixture(scope="session", autouse=True)
def cloth_jitter(request):
    """With ``--cloth-jitter=SEED``, every ``init_state`` position gets
    ``1e-7 sin(1e4 x + SEED)`` added: a function of the value alone, so equal states
    stay equal (same seed twice, one env batched or alone, torch against C++) and only
    the tests that read a threshold off a trajectory can feel it."""
    seed = request.config.getoption("--cloth-jitter")
    if seed is None:
        yield None
        return
    init_state = ClothSolver.init_state

    def jittered(self, *args, **kwargs):
        state = init_state(self, *args, **kwargs)
        state["pos"] = state["pos"] + 1e-7 * torch.sin(1e4 * state["pos"] + seed)
        return state

    ClothSolver.init_state = jittered
    yield seed
    ClothSolver.init_state = init_state


@pytest.fixture(scope="module")
def one_thread():
    """One torch thread for a module of small nets: they gain little from two, and on a
    shared 2-core machine a second thread that waits for a busy core makes each update
    3-10x slower. A module opts in with ``pytestmark = pytest.mark.usefixtures("one_thread")``.
    """
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture
def figure_files():
    """Checks that a ``fcvp-rl figure`` run folder holds every file the figure writes
    (:data:`fcvp_rl.reporting.files.FILES`), its ``config.yaml`` and the ``extra`` names given,
    none empty and every ``.png`` a PNG."""

    def check(run, extra=()) -> None:
        names = [*FILES.values(), "config.yaml", *extra]
        for name in names:
            assert (run / name).is_file() and (run / name).stat().st_size > 0, name
            if name.endswith(".png"):
                assert (run / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name

    return check
