"""Build script of the cnc_view ament_python package."""

from setuptools import find_packages, setup

PACKAGE = "cnc_view"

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
    description="A live view of the running graph in Foxglove (WebSocket server, decimated).",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "view = cnc_view.view_node:main",
        ],
    },
)
