"""The shape rules of the code base that a reader relies on: no function in src/ is longer than
80 lines (a longer one is split into steps that each say what they do), and the interface package
coop_teleop_msgs imports no other package of the project (the dependency direction is a tree)."""

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / 'src'
MAX_LINES = 80


def _python_files():
    return [p for p in SRC.rglob('*.py') if 'build' not in p.parts and 'install' not in p.parts]


def test_no_function_in_src_is_longer_than_80_lines():
    long = []
    for path in _python_files():
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_LINES:
                    long.append(f'{path.relative_to(SRC)}:{node.lineno} {node.name} ({lines} lines)')
    assert not long, long


def test_the_interface_package_imports_no_other_project_package():
    found = []
    for path in (SRC / 'coop_teleop_msgs').rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ''] if isinstance(node, ast.ImportFrom) and not node.level else [])
            found += [f'{path.name}: {n}' for n in names
                      if n.startswith('coop_teleop_') and not n.startswith('coop_teleop_msgs')]
    assert not found, found
