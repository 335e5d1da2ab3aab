"""The ament resource index, over every prefix in AMENT_PREFIX_PATH."""
import os


def prefixes():
    return [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]


def is_registered(prefix, package):
    marker = os.path.join(prefix, 'share', 'ament_index', 'resource_index', 'packages',
                          package)
    return os.path.isfile(marker)


def package_prefixes(package, *, accept_lib_dir=False):
    """Prefixes that provide `package`, overlays (earlier entries) first."""
    found = []
    for prefix in prefixes():
        if is_registered(prefix, package) or (
                accept_lib_dir and os.path.isdir(os.path.join(prefix, 'lib', package))):
            found.append(prefix)
    return found


class PackageNotFound(LookupError):
    def __init__(self, package):
        super().__init__(f"package '{package}' not found, searching: {prefixes()}")
        self.package = package
