"""The kernel signature convention of warpcatch.sim.kernels and warpcatch.sim.state_kernels:
``# In:`` then ``# Out:`` groups, ``_in`` / ``_out`` on arrays, and launch wrappers that pass
their arguments in the signature's order. Nothing here compiles or launches a kernel."""

import inspect

import pytest
import warp as wp

from warpcatch.sim import kernels as RK
from warpcatch.sim import state_kernels as SK


def _kernels(module):
    return [v for v in vars(module).values() if isinstance(v, wp.Kernel) and v.func.__module__ == module.__name__]


ALL_KERNELS = _kernels(RK) + _kernels(SK)


@pytest.mark.parametrize("kernel", ALL_KERNELS, ids=lambda k: k.key)
def test_signature_groups_and_suffixes(kernel):
    args = kernel.adj.args
    for a in args:
        if wp.types.is_array(a.type):
            assert a.label.endswith(("_in", "_out")), f"{kernel.key}: array {a.label} lacks _in/_out"
        else:
            assert not a.label.endswith(("_in", "_out")), f"{kernel.key}: scalar {a.label} has a suffix"
    outs = [i for i, a in enumerate(args) if a.label.endswith("_out")]
    assert outs, f"{kernel.key} writes nothing"
    assert outs == list(range(outs[0], len(args))), f"{kernel.key}: outputs must come last"
    src = inspect.getsource(kernel.func)
    sig = src[src.index("(") : src.index("\n):")]
    assert "# Out:" in sig
    if outs[0] > 0:
        assert "# In:" in sig and sig.index("# In:") < sig.index("# Out:")


class _Arg:
    shape = (4, 3)

    def __init__(self, name):
        self.name = name


WRAPPERS = [(getattr(SK, f"launch_{k.key}"), k) for k in _kernels(SK)]


def test_every_state_kernel_has_a_wrapper():
    assert len(WRAPPERS) == len(_kernels(SK))


@pytest.mark.parametrize("wrapper,kernel", WRAPPERS, ids=lambda x: getattr(x, "__name__", ""))
def test_state_wrapper_passes_signature_order(monkeypatch, wrapper, kernel):
    seen = {}

    def fake_launch(k, dim, inputs=(), outputs=(), **kw):
        seen.update(kernel=k, inputs=list(inputs), outputs=list(outputs))

    monkeypatch.setattr(wp, "launch", fake_launch)
    params = inspect.signature(wrapper).parameters
    assert all(p.kind is inspect.Parameter.KEYWORD_ONLY for p in params.values())
    wrapper(**{name: (7 if name == "naconmax" else _Arg(name)) for name in params})
    labels = [a.label for a in kernel.adj.args]
    assert seen["kernel"] is kernel
    assert [a.name for a in seen["inputs"] + seen["outputs"]] == labels
    assert all(a.name.endswith("_out") for a in seen["outputs"])
    assert not any(a.name.endswith("_out") for a in seen["inputs"])
