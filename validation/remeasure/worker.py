"""The worker of one build: a long-lived process in the build's worktree that renders frames on request.

    python -c "$(cat worker.py)"       # run by the build's python in its worktree (validation.remeasure.session)

It imports only the standard library and the build's own ``phong`` (the worktree comes first on its
path), so any commit with ``phong.load_scene`` and ``phong.render.Renderer`` can be measured. It talks
in JSON lines, one request on stdin, one answer on stdout:

    {"op": "load", "scenes": [PATH, ...], "warmup": 2, "threads": 1} -> {"ok": true, "phong": FILE, "scenes": [...]}
    {"op": "frame", "scene": I}                        -> {"ok": true, "timings": {pass: seconds, ..., "total": s}}
    {"op": "quit"} (or the end of stdin)               -> the process ends

``load`` sets Dr.Jit's thread count (``threads``; 0 or none: Dr.Jit's own), uploads every scene once
(a ``Renderer`` each) and renders each ``warmup`` frames, untimed:
its kernels are compiled (or loaded from Dr.Jit's cache) before any frame is timed. A ``frame`` is one
``Renderer.render()`` of the scene at its own settings; its timings are the renderer's own (every pass,
and ``total``, the wall time of the whole call with the host's work between kernels). An error is the
answer ``{"ok": false, "error": ONE_LINE}``, the worker ready for the next request. The answers go to
the stdout the worker was started with; anything else printed (Dr.Jit's own messages) goes to stderr.
"""
import json
import os
import sys


def _one_line(e: BaseException) -> str:
    text = " ".join(str(e).split()) or type(e).__name__
    return f"{type(e).__name__}: {text}"[:400]


def _load(request: dict, renderers: list) -> dict:
    import drjit as dr

    import phong
    from phong.render import Renderer
    if request.get("threads"):
        dr.set_thread_count(int(request["threads"]))
    renderers.clear()
    shown = []
    for path in request["scenes"]:
        scene = phong.load_scene(path)
        renderer = Renderer(scene)
        for _ in range(int(request.get("warmup", 2))):
            frame = renderer.render()
        renderers.append(renderer)
        shown.append({"name": scene.name, "width": frame.stats.get("width"), "height": frame.stats.get("height")})
    return {"ok": True, "phong": phong.__file__, "scenes": shown}


def _frame(request: dict, renderers: list) -> dict:
    frame = renderers[int(request["scene"])].render()
    return {"ok": True, "timings": {k: float(v) for k, v in frame.timings.items()}}


def main() -> None:
    answers = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)                       # stdout is the protocol's: every other print goes to stderr
    sys.stdout = sys.stderr
    renderers: list = []
    for line in sys.stdin:
        if not line.strip():
            continue
        try:
            request = json.loads(line)
            if request.get("op") == "quit":
                break
            answer = (_load if request.get("op") == "load" else _frame)(request, renderers)
        except Exception as e:          # noqa: BLE001 - every failure is an answer; the driver says what it means
            answer = {"ok": False, "error": _one_line(e)}
        answers.write(json.dumps(answer) + "\n")


if __name__ == "__main__":
    main()
