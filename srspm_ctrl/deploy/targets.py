"""Building an export: the host's libraries and harness (``make``), and a Cortex-M7 cross-build with its sizes."""

import json
import shutil
import subprocess
from pathlib import Path

from ..build.codegen import find_compiler
from ..errors import SrspmError, short
from .c_code import DAQP_SOURCES, DAQP_WARNINGS, HOST_FLAGS, MANIFEST, template

__all__ = ["build_library", "cross_build", "TARGETS", "CROSS_PACKAGES", "MCU_FLAGS"]

TARGETS = ("host", "cortex-m7")
CROSS_PACKAGES = "gcc-arm-none-eabi libnewlib-arm-none-eabi"
"""The Debian packages of the Cortex-M cross toolchain."""


def build_library(out_dir, compiler=None, targets=()):
    """``make`` an export (or the same commands without make): returns the shared library's path.

    ``targets``: the Makefile's targets to build (default all: both libraries and ``rt_loop``).

    Raises
    ------
    SrspmError
        No C compiler, or the build failed (its first lines).
    """
    out = Path(out_dir)
    manifest = json.loads((out / MANIFEST).read_text())
    name = manifest["name"]
    cc = compiler or find_compiler()
    if cc is None:
        raise SrspmError("building the library needs a C compiler (set CC)")
    env_make = shutil.which("make")
    if env_make:
        cmd = [env_make, "-s", f"CC={cc}", *targets]
    else:  # the shared library in one command
        solver = [f"solver/daqp/{s}.c" for s in DAQP_SOURCES] if manifest["solver"] else []
        single = ["-DDAQP_SINGLE_PRECISION"] if manifest["precision"] == "single" else []
        cmd = [cc, *HOST_FLAGS, "-Wall", "-Wextra", "-Werror", DAQP_WARNINGS, *single, "-fPIC", "-shared", "-Isolver",
               "-Isolver/daqp", f"{name}.c", *solver, "-o", f"lib{name}.so", "-lm"]
    build = subprocess.run(cmd, cwd=out, capture_output=True, text=True)
    if build.returncode != 0:
        raise SrspmError(f"{' '.join(cmd)} failed: {short(build.stderr or build.stdout, 400)}")
    return out / f"lib{name}.so"


MCU_FLAGS = ("-mcpu=cortex-m7", "-mthumb", "-mfpu=fpv5-sp-d16", "-mfloat-abi=hard", "-O2", "-ffunction-sections",
             "-fdata-sections", "-Wall", "-Wextra", "-Werror")


def cross_build(out_dir, compiler="arm-none-eabi-gcc"):
    """Compile and link a single-precision export for a Cortex-M7; write and return ``sizes.json``.

    ``text``, ``data``, ``bss`` [bytes] of the linked image (``arm-none-eabi-size``, the controller and newlib's
    start-up together) and of the controller's object alone (``object``, with the QP solver's objects under
    ``solver``), and ``stack_step`` [bytes]: the stack of ``NAME_step`` and everything it calls
    (``-fstack-usage`` of every function of the generated file and of the solver, summed: an upper bound, the
    call chain being shorter), with the per-function figures.

    Raises
    ------
    SrspmError
        No cross compiler (naming the Debian packages), a double-precision export, a failed build.
    """
    out = Path(out_dir)
    manifest = json.loads((out / MANIFEST).read_text())
    name = manifest["name"]
    gcc = shutil.which(compiler)
    if gcc is None:
        raise SrspmError(f"--target cortex-m7 needs the cross compiler {compiler}: apt-get install {CROSS_PACKAGES}")
    if manifest["precision"] != "single":
        raise SrspmError("a Cortex-M7 build takes the single-precision export (--precision single)")
    mcu = out / "cortex-m7"
    mcu.mkdir(exist_ok=True)
    streamed = manifest.get("preview") is not None  # the window the front end would fill, here empty
    (mcu / "main.c").write_text(template("mcu_main.c.in").format(
        name=name, upper=name.upper(), preview_arg=", preview" if streamed else "",
        preview_decl=(f"static casadi_real preview[{name.upper()}_PREVIEW_SAMPLES * {name.upper()}_PREVIEW_STRIDE];\n"
                      if streamed else "")))
    solver = DAQP_SOURCES if manifest["solver"] else ()
    steps = [[gcc, *MCU_FLAGS, "-fstack-usage", "-I..", "-I../solver", "-c", f"../{name}.c", "-o", f"{name}.o"],
             *([gcc, *MCU_FLAGS, DAQP_WARNINGS, "-DDAQP_SINGLE_PRECISION", "-fstack-usage", "-I../solver/daqp", "-c",
                f"../solver/daqp/{s}.c", "-o", f"daqp_{s}.o"] for s in solver),
             [gcc, *MCU_FLAGS, "-I..", "-c", "main.c", "-o", "main.o"],
             [gcc, *MCU_FLAGS[:4], "--specs=nosys.specs", "-Wl,--gc-sections", "main.o", f"{name}.o",
              *(f"daqp_{s}.o" for s in solver), "-o", f"{name}.elf", "-lm"]]
    for cmd in steps:
        run = subprocess.run(cmd, cwd=mcu, capture_output=True, text=True)
        if run.returncode != 0:
            raise SrspmError(f"{' '.join(cmd)} failed: {short(run.stderr or run.stdout, 400)}")
    size_tool = shutil.which("arm-none-eabi-size") or "arm-none-eabi-size"

    def sizes(path):
        text = subprocess.run([size_tool, path], cwd=mcu, capture_output=True, text=True, check=True).stdout
        values = text.splitlines()[1].split()
        return {"text": int(values[0]), "data": int(values[1]), "bss": int(values[2])}

    image, objects = sizes(f"{name}.elf"), sizes(f"{name}.o")
    if solver:
        objects["solver"] = {key: sum(sizes(f"daqp_{s}.o")[key] for s in solver) for key in ("text", "data", "bss")}
    stack = {}
    for listing in [f"{name}.su", *(f"daqp_{s}.su" for s in solver)]:
        for line in (mcu / listing).read_text().splitlines():
            where, amount, _ = line.split("\t")
            stack[where.rsplit(":", 1)[-1]] = int(amount)
    report = {**image, "object": objects, "stack_step": int(sum(stack.values())), "stack_functions": stack,
              "flash": image["text"] + image["data"], "ram": image["data"] + image["bss"],
              "compiler": subprocess.run([gcc, "--version"], capture_output=True, text=True).stdout.splitlines()[0],
              "flags": list(MCU_FLAGS)}
    (out / "sizes.json").write_text(json.dumps(report, indent=2) + "\n")
    return report
