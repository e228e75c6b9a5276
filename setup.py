"""dexdlo_suite: the DexDLO tasks as a dm_control composer suite.

Versions are pinned to the ones the test suite ran on (BUILD_NOTES.md says
why): MuJoCo results are bit-for-bit reproducible only on one version.
torch is pinned to 2.13.0: on the build machine this resolves to a local CPU
wheel; an unpinned torch pulls a multi-GB CUDA build.

`dexdlo_suite._contact` is the contact-state test in C (geometry.py). It is
optional: without a C compiler the install goes on and the test runs as its
NumPy definition (the same answers, slower, and a warning).
-ffp-contract=off: no fused multiply-adds, so every platform rounds alike.

The binaries in agents/ are installed as the package `dexdlo_suite_agents`
(a name that cannot collide with another project's `agents`) and as console
scripts; in a checkout, `python -m agents.train` etc. run the same code.
"""

import os

import setuptools

with open(os.path.join(os.path.dirname(os.path.abspath(__file__)),
                       'README.md'), encoding='utf-8') as readme:
  LONG_DESCRIPTION = readme.read()
AGENTS_PACKAGE = 'dexdlo_suite_agents'
# Console script -> agents module; each module's `run()` calls absl's app.run.
CONSOLE_SCRIPTS = {
    'dexdlo-train': 'train',
    'dexdlo-evaluate': 'evaluate',
    'dexdlo-render': 'render',
    'dexdlo-plot': 'plot',
    'dexdlo-benchmark': 'benchmark',
    'dexdlo-sweep': 'sweep',
    'dexdlo-tsne': 'tsne',
}

setuptools.setup(
    name='dexdlo_suite',
    version='0.1.0',
    description='DexDLO: goal-conditioned dexterous manipulation of '
                'deformable linear objects, as a dm_control composer suite.',
    long_description=LONG_DESCRIPTION,
    long_description_content_type='text/markdown',
    # The SPDX expression (PEP 639, core metadata License-Expression). No
    # license classifier: setuptools deprecates them, with a build warning.
    license_expression='Apache-2.0',
    license_files=['LICENSE'],
    project_urls={
        'Paper': 'https://arxiv.org/abs/2312.15204',
    },
    classifiers=[
        'Programming Language :: Python :: 3',
        'Topic :: Scientific/Engineering :: Artificial Intelligence',
    ],
    packages=setuptools.find_packages(include=['dexdlo_suite*'])
    + ['dexdlo_suite.assets', AGENTS_PACKAGE],
    package_dir={'dexdlo_suite.assets': 'assets', AGENTS_PACKAGE: 'agents'},
    entry_points={'console_scripts': [
        f'{script} = {AGENTS_PACKAGE}.{module}:run'
        for script, module in CONSOLE_SCRIPTS.items()]},
    package_data={'dexdlo_suite.assets': ['*.xml', 'gaits.json', 'policies/*.npz',
                                          'policies/*.json']},
    ext_modules=[setuptools.Extension(
        'dexdlo_suite._contact', sources=['dexdlo_suite/_contact.c'],
        extra_compile_args=['-O2', '-ffp-contract=off'], optional=True)],
    python_requires='>=3.10',
    install_requires=[
        'absl-py>=2.1',
        'dm-control==1.0.52',
        'dm-env==1.6',
        'mujoco==4.0.1',
        'mujoco-menagerie==2026.10.4',
        'numpy>=1.26',
    ],
    extras_require={
        'train': [
            'torch==2.13.0',
            'stable-baselines3==2.9.2',
            'gymnasium==1.4.0',
            'shimmy==2.0.1',
            'tensorboard>=2.16',
            'matplotlib>=3.8',
            'tqdm>=4.66',
            'rich>=13',
        ],
        'render': [
            'imageio>=2.34',
            'imageio-ffmpeg>=0.5',
            'pillow>=10.1',  # ImageFont.load_default(size=...)
            'rich>=13',  # The frames' progress bar (agents/progress.py).
        ],
        # agents.sweep: the paper's experiments on Ray Tune (2.61 is the
        # version tested; every machine of a cluster needs the same).
        'sweep': [
            'ray[tune]>=2.61',
        ],
        # agents.tsne: the t-SNE of the hand's joints (1.9 tested).
        'tsne': [
            'scikit-learn>=1.9',
        ],
        'test': [
            'pytest>=8',
            # tests/test_packaging.py builds the sdist and the wheel with
            # this environment's setuptools (python -m build --no-isolation).
            'build>=1.2',
            'setuptools>=77',  # bdist_wheel built in; license_expression.
        ],
    },
)
