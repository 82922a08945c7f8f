#!/usr/bin/env python3
"""A small stand-in for the ``ros2`` command, for machines with ROS 2 from PyPI wheels.

The ROS 2 Jazzy wheels on PyPI have no ros2cli. This stand-in implements the few verbs lf uses,
with the same lookup rules as ros2cli:

  ros2 run <package> <executable> [args ...]   run lib/<package>/<executable> of the package's
                                                install prefix, found through the ament index
  ros2 pkg list                                 packages in the ament index
  ros2 pkg prefix <package>                     a package's install prefix
  ros2 pkg executables [<package>]              executables in lib/<package>/

Arguments after the executable, ``--ros-args ...`` included, are passed through unchanged.
Where the real ros2cli is installed (native ROS 2), use it instead; scripts/setup.sh installs
this stand-in only when no other ``ros2`` is on PATH.
"""

import argparse
import os
import sys

STANDIN_NOTE = ('This is lf\'s stand-in for ros2cli (the PyPI wheels of ROS 2 Jazzy have none); '
                'it implements "run" and "pkg list|prefix|executables" only.')


def _prefix(package: str) -> str:
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        return get_package_prefix(package)
    except PackageNotFoundError:
        sys.exit(f"Package '{package}' not found (searched AMENT_PREFIX_PATH="
                 f"{os.environ.get('AMENT_PREFIX_PATH', '')!r}; did you source scripts/env.sh?)")


def _executables(package: str) -> list:
    lib = os.path.join(_prefix(package), 'lib', package)
    if not os.path.isdir(lib):
        return []
    return sorted(name for name in os.listdir(lib)
                  if os.path.isfile(os.path.join(lib, name))
                  and os.access(os.path.join(lib, name), os.X_OK))


def _run(package: str, executable: str, argv: list) -> None:
    path = os.path.join(_prefix(package), 'lib', package, executable)
    if not (os.path.isfile(path) and os.access(path, os.X_OK)):
        found = ', '.join(_executables(package)) or 'none'
        sys.exit(f"No executable found: '{executable}' in package '{package}' "
                 f'(it has: {found})')
    sys.stdout.flush()
    os.execv(path, [path] + argv)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(prog='ros2', description=__doc__.split('\n\n')[0],
                                     epilog=STANDIN_NOTE)
    sub = parser.add_subparsers(dest='verb', metavar='{run,pkg}')
    run = sub.add_parser('run', help='run an executable of a package', epilog=STANDIN_NOTE)
    run.add_argument('package')
    run.add_argument('executable')
    run.add_argument('argv', nargs=argparse.REMAINDER,
                     help='passed to the executable unchanged (including --ros-args ...)')
    pkg = sub.add_parser('pkg', help='look up packages', epilog=STANDIN_NOTE)
    pkg_sub = pkg.add_subparsers(dest='pkg_verb', metavar='{list,prefix,executables}')
    pkg_sub.add_parser('list', help='list the packages in the ament index')
    prefix = pkg_sub.add_parser('prefix', help="print a package's install prefix")
    prefix.add_argument('package')
    exes = pkg_sub.add_parser('executables', help="list a package's executables")
    exes.add_argument('package', nargs='?')

    # "ros2 run pkg exe --help" must reach the executable, so split before argparse sees it.
    if len(argv) >= 3 and argv[0] == 'run' and not argv[1].startswith('-'):
        _run(argv[1], argv[2], argv[3:])
    args = parser.parse_args(argv)
    if args.verb == 'run':
        _run(args.package, args.executable, args.argv)
    elif args.verb == 'pkg' and args.pkg_verb == 'list':
        from ament_index_python.packages import get_packages_with_prefixes
        print('\n'.join(sorted(get_packages_with_prefixes())))
    elif args.verb == 'pkg' and args.pkg_verb == 'prefix':
        print(_prefix(args.package))
    elif args.verb == 'pkg' and args.pkg_verb == 'executables':
        from ament_index_python.packages import get_packages_with_prefixes
        packages = [args.package] if args.package else sorted(get_packages_with_prefixes())
        for package in packages:
            for exe in _executables(package):
                print(package, exe)
    else:
        parser.print_help()
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
