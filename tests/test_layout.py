"""The package's layers import downwards only, and its modules stay small (issue 10).
The device scripts parse."""

import ast
import subprocess
from pathlib import Path

PKG = Path(__file__).resolve().parent.parent / "mjx_posture"
# A layer may not import any of these (the runtime never the offline tools either).
FORBIDDEN = {
    "sim": ("learn", "eval", "modeltools"),
    "learn": ("eval", "modeltools"),
    "eval": ("modeltools",),
}
COMMANDS = ("evaluate", "render", "es", "imitation", "ppo", "pretrained", "build_model", "validate", "apg",
            "critic_check", "train")


def _imports(path):
    """Every mjx_posture module a file imports, as dotted names below the package."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("mjx_posture"):
            base = node.module.split(".")[1:]
            names.add(".".join(base))
            names.update(".".join(base + [a.name]) for a in node.names)
        elif isinstance(node, ast.Import):
            names.update(a.name.split(".", 1)[1] for a in node.names if a.name.startswith("mjx_posture."))
    return {n for n in names if n}


def test_layers_import_downwards_only():
    bad = []
    for layer, forbidden in FORBIDDEN.items():
        for path in sorted((PKG / layer).glob("*.py")):
            for name in _imports(path):
                top = name.split(".")[0]
                if top in forbidden or (top in COMMANDS and "." not in name):
                    bad.append(f"{layer}/{path.name} imports mjx_posture.{name}")
    assert not bad, "\n".join(bad)


def test_modules_stay_small():
    sizes = {str(p.relative_to(PKG)): len(p.read_text().splitlines()) for p in PKG.rglob("*.py")}
    assert len(sizes) > 40  # the glob found the package
    assert not {k: n for k, n in sizes.items() if n > 400}, "modules over ~400 lines"
    assert sizes["learn/trainer.py"] <= 150, "the host runner grew past ~150 lines"


def test_commands_forward_to_their_layer():
    for name in COMMANDS[:-1]:  # train is the trainer's own command line
        text = (PKG / f"{name}.py").read_text()
        assert 'if __name__ == "__main__":' in text and len(text.splitlines()) < 15, name


def test_the_device_scripts_parse():
    # They run only on a lent card, where a syntax error costs a call of scarce device time.
    scripts = sorted((PKG.parent / "benchmarks").glob("*.sh"))
    assert scripts
    for sh in scripts:
        r = subprocess.run(["bash", "-n", str(sh)], capture_output=True, text=True)
        assert r.returncode == 0, f"{sh.name}: {r.stderr}"
