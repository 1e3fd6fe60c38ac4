"""Calling C functions from numba-compiled code by address.

``call_<ret>_<params>(address, *args)`` calls the C function at ``address`` (an int64) with the
signature its name spells: ``p`` a pointer (passed as int64), ``i`` a C int (passed as int64),
``d`` a double, ``v`` (as the return type) nothing. Because the address is an ordinary argument,
the compiled code that uses these can be cached on disk (numba freezes a ctypes function's
address into the code, which differs in every process). Nothing here checks the address or
the signature: the callers (:mod:`kinodyn.plants.c_api.bullet`, :mod:`kinodyn.plants.c_api.mujoco`)
take them from the library itself.
"""

from __future__ import annotations

from typing import Any

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

_LL = {"p": ir.IntType(64), "i": ir.IntType(32), "d": ir.DoubleType(), "v": ir.VoidType()}
_NB = {"p": types.int64, "i": types.int64, "d": types.float64, "v": types.none}


def _codegen(ret: str, params: str) -> tuple[Any, Any]:
    def codegen(context: Any, builder: Any, signature: Any, llargs: Any) -> Any:
        fnty = ir.FunctionType(_LL[ret], [_LL[c] for c in params])
        fn = builder.inttoptr(llargs[0], fnty.as_pointer())
        args = [builder.trunc(v, _LL["i"]) if c == "i" else v for c, v in zip(params, llargs[1:])]
        out = builder.call(fn, args)
        if ret == "v":
            return context.get_dummy_value()
        return builder.sext(out, ir.IntType(64)) if ret == "i" else out

    return _NB[ret](types.int64, *[_NB[c] for c in params]), codegen


def _c_call(ret: str, params: str) -> Any:
    """A numba intrinsic calling a C function ``ret f(params)`` at an integer address."""
    if len(params) == 1:

        def call1(typingctx: Any, fn: Any, a: Any) -> Any:
            return _codegen(ret, params)

        return intrinsic(call1)
    if len(params) == 2:

        def call2(typingctx: Any, fn: Any, a: Any, b: Any) -> Any:
            return _codegen(ret, params)

        return intrinsic(call2)
    if len(params) == 3:

        def call3(typingctx: Any, fn: Any, a: Any, b: Any, c: Any) -> Any:
            return _codegen(ret, params)

        return intrinsic(call3)

    if len(params) == 4:

        def call4(typingctx: Any, fn: Any, a: Any, b: Any, c: Any, d: Any) -> Any:
            return _codegen(ret, params)

        return intrinsic(call4)

    if len(params) == 6:

        def call6(typingctx: Any, fn: Any, a: Any, b: Any, c: Any, d: Any, e: Any, f: Any) -> Any:
            return _codegen(ret, params)

        return intrinsic(call6)

    def call7(
        typingctx: Any, fn: Any, a: Any, b: Any, c: Any, d: Any, e: Any, f: Any, g: Any
    ) -> Any:
        return _codegen(ret, params)

    return intrinsic(call7)


call_p_p = _c_call("p", "p")  # b3InitStepSimulationCommand(h)
call_p_pp = _c_call("p", "pp")  # b3SubmitClientCommandAndWaitStatus(h, cmd)
call_p_pi = _c_call("p", "pi")  # b3RequestActualStateCommandInit(h, body)
call_p_pii = _c_call("p", "pii")  # b3JointControlCommandInit2(h, body, mode)
call_i_pid = _c_call("i", "pid")  # b3JointControlSetDesiredForceTorque(cmd, dof, tau)
call_i_ppip = _c_call("i", "ppip")  # b3GetJointState(h, status, joint, out), b3GetLinkState
call_v_piippi = _c_call("v", "piippi")  # b3ApplyExternalForce(cmd, body, link, f, p, frame)
call_i_pi = _c_call("i", "pi")  # b3RequestActualStateCommandComputeForwardKinematics(cmd, 1)
call_v_pp = _c_call("v", "pp")  # mj_step(m, d), mj_kinematics(m, d)
call_v_pppppip = _c_call("v", "pppppip")  # mj_applyFT(m, d, f, torque, point, body, qfrc)
