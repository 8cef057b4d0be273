"""The console command starts on the car's base install (torch unavailable) and reports errors in one line."""

from __future__ import annotations

import subprocess
import sys

BLOCK_TORCH = (
    "import sys\n"
    "for name in ('torch', 'torchvision', 'lightning', 'torchmetrics', 'mlflow'):\n"
    "    sys.modules[name] = None  # any import of them now raises ImportError\n"
    "from steerfuse.cli import main\n"
    "sys.exit(main(sys.argv[1:]))\n"
)


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", BLOCK_TORCH, *args], capture_output=True, text=True, timeout=120
    )


def test_help_and_version_start_without_torch() -> None:
    result = run_cli("--help")
    assert result.returncode == 0, result.stderr
    assert "COMMAND" in result.stdout
    result = run_cli("--version")
    assert result.returncode == 0 and result.stdout.startswith("steerfuse ")


def test_every_subcommand_help_starts_without_torch() -> None:
    from steerfuse.cli import COMMANDS

    for name, entry in COMMANDS.items():
        names = [[name, inner] for inner in entry] if isinstance(entry, dict) else [[name]]
        for argv in names:
            result = run_cli(*argv, "--help")
            assert result.returncode == 0, (argv, result.stderr)


def test_unknown_command_is_a_usage_error() -> None:
    result = run_cli("fly")
    assert result.returncode == 2
    assert "invalid choice" in result.stderr
