"""The paper's reported numbers: the only source of rows marked "reported, not reproduced here".

No submission can produce such a row: its names may not contain :data:`RESERVED` words.
"""

from __future__ import annotations

from ..protocols.specs import ROBUSTNESS_TASKS, TRANSFER_TASKS

MARKER = "(paper, reported, not reproduced here)"
RESERVED = ("reported", "reproduced")  # case-insensitive, anywhere in a submission's labels
#: Every reported row learns from the reward and demonstrations: DreamerfD, and the authors'
#: DreamerV2 baseline, which keeps their demonstration updates (BC weight 0).
SUPERVISION = "reward+demos"
TRAIN = (("DreamerfD", "0.80 (reported, standard needle)", 0.80),
         ("DreamerV2", "≈ 0 at 140k steps (reported)", 0.0))  # (agent, final success, sort key)
TRANSFER = dict(zip(TRANSFER_TASKS, (0.80, 0.84, 0.68, 0.77, 0.72)))
ROBUSTNESS = dict(zip(ROBUSTNESS_TASKS, (0.80, 0.78)))
#: The paper's values beside each evaluation protocol's board section (none: no paper values).
BY_PROTOCOL = {"paper-transfer": TRANSFER, "family-transfer": TRANSFER,
               "paper-robustness": ROBUSTNESS}

#: The authors' own DreamerfD learning curve on the standard needle (success rate of the
#: evaluation episodes at each mark, one seed, about 20 episodes per mark), rounded to 3 places.
CURVE_SOURCE = ("linhongbin/DreamerfD @ e0d95cc, example/plot/data/performance/learning_curve/"
                "run-ours-tag-scalars_eval_sucess_eps_rate.csv")
CURVE_TASK = TRANSFER_TASKS[0]
CURVE: tuple[tuple[int, float], ...] = (
    (2000, 0.095), (4000, 0.200), (6000, 0.100), (8000, 0.150), (10000, 0.300), (12000, 0.190),
    (14000, 0.200), (16000, 0.200), (18000, 0.238), (20000, 0.250), (22000, 0.300), (24000, 0.250),
    (26000, 0.381), (28000, 0.300), (30000, 0.250), (32000, 0.200), (34000, 0.250), (36000, 0.200),
    (38000, 0.350), (40000, 0.429), (42000, 0.250), (44000, 0.150), (46000, 0.238), (48000, 0.150),
    (50000, 0.500), (52000, 0.381), (54000, 0.550), (56000, 0.650), (58000, 0.400), (60000, 0.400),
    (62000, 0.350), (64000, 0.450), (66000, 0.700), (68000, 0.550), (70000, 0.500), (72000, 0.500),
    (74000, 0.600), (76000, 0.550), (78000, 0.450), (80000, 0.381), (82000, 0.381), (84000, 0.524),
    (86000, 0.750), (88000, 0.450), (90000, 0.565), (92000, 0.650), (94000, 0.500), (96000, 0.750),
    (98000, 0.700), (100000, 0.850), (102000, 0.900), (104000, 0.800), (106000, 0.800),
    (108000, 0.700), (110000, 0.750), (112000, 0.800), (114000, 0.700), (116000, 0.762),
    (118000, 0.600), (120000, 0.750), (122000, 0.700), (124000, 0.900), (126000, 0.750),
    (128000, 0.800), (130000, 0.750), (132000, 0.750), (134000, 0.900), (136000, 0.850),
    (138000, 0.700), (140000, 0.900),
)


def curve_until(steps: int) -> tuple[tuple[int, float], ...]:
    """The authors' curve up to ``steps`` environment steps."""
    return tuple((s, v) for s, v in CURVE if s <= steps)

#: The performance study: DreamerfD "converged after 134k training timesteps, reaching 80%".
CONVERGED_AT = 134_000
#: The robustness study at η = 0.5: "the reduction in success rate was 19% compared to our
#: baseline (η = 0)"; the paper gives no η = 0.5 value beside it.
NOISE50_DROP = 0.19
#: The ablation study (a figure of curves; the text gives no values): each ablation learns
#: below DreamerfD ("significantly" for No BC and No Actor Grad).
ABLATIONS = {"dreamerfd-no-bc": "No BC", "dreamerfd-no-actor-grad": "No Actor Grad",
             "dreamerfd-no-dsa": "No DSA", "dreamerfd-no-clutch": "No Virtual Clutch"}
ABLATION_RESULT = "below DreamerfD (curves in the paper's ablation figure, no values given)"
