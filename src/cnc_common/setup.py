"""Build script of the cnc_common ament_python package."""

from setuptools import find_packages, setup

PACKAGE = "cnc_common"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="CNC contouring team",
    maintainer_email="cnc-contouring@example.invalid",
    description=(
        "The graph contract: topics, sample stamps, QoS, parameter specs, CDR codecs, the node "
        "runner, error base classes, Table A.2 and the transfer-function type."
    ),
    license="Apache-2.0",
    tests_require=["pytest"],
)
