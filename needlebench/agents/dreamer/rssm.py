"""The recurrent state-space model with discrete latents (DreamerV2).

State: ``deter`` (GRU state h) and ``stoch`` (``stoch`` one-hot categoricals of ``classes``
classes, sampled with straight-through gradients). The model feature is ``[z, h]``.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

State = dict[str, torch.Tensor]


class LayerNormGRUCell(nn.Module):
    """DreamerV2's GRU: one linear layer, LayerNorm, and a reset gate on the whole candidate.

    ``h' = u · tanh(r · c) + (1 − u) · h`` with ``u = σ(u_pre − 1)`` (update biased towards
    keeping the state), unlike ``nn.GRUCell`` whose reset gate only scales the hidden part.
    """

    def __init__(self, inp: int, size: int) -> None:
        super().__init__()
        self.size = size
        self.linear = nn.Linear(inp + size, 3 * size, bias=False)
        self.norm = nn.LayerNorm(3 * size)

    def forward(self, x: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
        parts = self.norm(self.linear(torch.cat([x, h], -1)))
        reset, cand, update = parts.split(self.size, -1)
        reset = torch.sigmoid(reset)
        cand = torch.tanh(reset * cand)
        update = torch.sigmoid(update - 1)
        return update * cand + (1 - update) * h


def sample_index(probs: torch.Tensor, noise: torch.Tensor | None = None) -> torch.Tensor:
    """Categorical samples by inverting the CDF at ``noise`` (uniform in [0, 1), shape
    ``probs.shape[:-1]``; drawn here when None). Cheaper than ``torch.distributions``."""
    if noise is None:
        noise = torch.rand(probs.shape[:-1], device=probs.device)
    below = (probs.detach().cumsum(-1) <= noise.unsqueeze(-1).to(probs.dtype)).sum(-1)
    return below.clamp(max=probs.shape[-1] - 1)


def straight_through_sample(logits: torch.Tensor, noise: torch.Tensor | None = None
                            ) -> torch.Tensor:
    """One-hot sample whose gradient is that of the probabilities."""
    probs = logits.softmax(-1)
    onehot = F.one_hot(sample_index(probs, noise), logits.shape[-1]).to(probs.dtype)
    return onehot + probs - probs.detach()


def categorical_kl(lhs: torch.Tensor, rhs: torch.Tensor) -> torch.Tensor:
    """KL(lhs ‖ rhs) for logits (..., stoch, classes), summed over the latents."""
    lp, rp = lhs.log_softmax(-1), rhs.log_softmax(-1)
    return (lp.exp() * (lp - rp)).sum((-2, -1))


def kl_balance(post_logits: torch.Tensor, prior_logits: torch.Tensor, balance: float = 0.8,
               free: float = 0.0) -> torch.Tensor:
    """DreamerV2's KL balancing: ``balance`` trains the prior, ``1 − balance`` the posterior."""
    to_prior = categorical_kl(post_logits.detach(), prior_logits)
    to_post = categorical_kl(post_logits, prior_logits.detach())
    if free > 0:
        to_prior, to_post = to_prior.clamp(min=free), to_post.clamp(min=free)
    return balance * to_prior + (1 - balance) * to_post


class RSSM(nn.Module):
    def __init__(self, embed: int, actions: int, deter: int, stoch: int, classes: int,
                 units: int) -> None:
        super().__init__()
        self.deter, self.stoch, self.classes, self.actions = deter, stoch, classes, actions
        self.img_in = nn.Sequential(nn.Linear(stoch * classes + actions, units),
                                    nn.LayerNorm(units), nn.ELU())
        self.cell = LayerNormGRUCell(units, deter)
        self.img_out = nn.Sequential(nn.Linear(deter, units), nn.LayerNorm(units), nn.ELU(),
                                     nn.Linear(units, stoch * classes))
        self.obs_out = nn.Sequential(nn.Linear(deter + embed, units), nn.LayerNorm(units),
                                     nn.ELU(), nn.Linear(units, stoch * classes))

    @property
    def feat_dim(self) -> int:
        return self.stoch * self.classes + self.deter

    def initial(self, batch: int, device=None) -> State:
        return {"deter": torch.zeros(batch, self.deter, device=device),
                "stoch": torch.zeros(batch, self.stoch, self.classes, device=device),
                "logits": torch.zeros(batch, self.stoch, self.classes, device=device)}

    @staticmethod
    def feat(state: State) -> torch.Tensor:
        return torch.cat([state["stoch"].flatten(-2), state["deter"]], -1)

    def _latent(self, logits: torch.Tensor, sample: bool = True,
                noise: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        logits = logits.reshape(*logits.shape[:-1], self.stoch, self.classes)
        if not sample:  # the mode: deterministic filtering for greedy evaluation
            return logits, F.one_hot(logits.argmax(-1), self.classes).to(logits.dtype)
        return logits, straight_through_sample(logits, noise)

    def _deter(self, prev: State, action: torch.Tensor) -> torch.Tensor:
        """h_t = f(h_{t−1}, z_{t−1}, a_{t−1})."""
        return self.cell(self.img_in(torch.cat([prev["stoch"].flatten(-2), action], -1)),
                         prev["deter"])

    def img_step(self, prev: State, action: torch.Tensor, sample: bool = True,
                 noise: torch.Tensor | None = None) -> State:
        """Prior: h_t = f(h_{t−1}, z_{t−1}, a_{t−1}), ẑ_t ~ p(z_t | h_t)."""
        deter = self._deter(prev, action)
        logits, stoch = self._latent(self.img_out(deter), sample, noise)
        return {"deter": deter, "stoch": stoch, "logits": logits}

    def embed_input(self, embed: torch.Tensor) -> torch.Tensor:
        """The embedding's share of the posterior's first layer (the layer is linear in
        ``[h, e]``, so it is computed once for a whole sequence, outside the loop)."""
        linear = self.obs_out[0]
        return F.linear(embed, linear.weight[:, self.deter:], linear.bias)

    def obs_step(self, prev: State, action: torch.Tensor, embed: torch.Tensor,
                 is_first: torch.Tensor, sample: bool = True,
                 noise: torch.Tensor | None = None, embed_in: torch.Tensor | None = None
                 ) -> tuple[State, State]:
        """Posterior z_t ~ q(z_t | h_t, x_t) and the prior's logits (no prior sample: nothing
        uses it); ``is_first`` resets state and previous action.

        ``sample=False`` takes the latents' modes instead of samples; ``noise`` fixes the
        samples (see :func:`sample_index`); ``embed_in`` is :meth:`embed_input` of ``embed``.
        """
        keep = (1.0 - is_first.float()).unsqueeze(-1)
        prev = {k: v * keep.reshape(-1, *([1] * (v.dim() - 1))) for k, v in prev.items()}
        deter = self._deter(prev, action * keep)
        prior = self.img_out(deter).reshape(*deter.shape[:-1], self.stoch, self.classes)
        embed_in = self.embed_input(embed) if embed_in is None else embed_in
        hidden = F.linear(deter, self.obs_out[0].weight[:, :self.deter]) + embed_in
        logits, stoch = self._latent(self.obs_out[1:](hidden), sample, noise)
        return {"deter": deter, "stoch": stoch, "logits": logits}, {"deter": deter,
                                                                    "logits": prior}

    def noise(self, batch: int, length: int, device=None) -> torch.Tensor:
        """Uniform noise that fixes :meth:`observe`'s posterior samples: (batch, length, stoch)."""
        return torch.rand(batch, length, self.stoch, device=device)

    def observe(self, embed: torch.Tensor, action: torch.Tensor, is_first: torch.Tensor,
                state: State | None = None, noise: torch.Tensor | None = None
                ) -> tuple[State, State]:
        """Run over (B, T) sequences; ``action[:, t]`` is the action that led to step t.

        ``noise`` (from :meth:`noise`; drawn here when None) fixes the latent samples.
        """
        b, t = embed.shape[:2]
        state = state or self.initial(b, embed.device)
        noise = self.noise(b, t, embed.device) if noise is None else noise
        embed_in = self.embed_input(embed)
        posts, priors = [], []
        for i in range(t):
            state, prior = self.obs_step(state, action[:, i], embed[:, i], is_first[:, i],
                                         noise=noise[:, i], embed_in=embed_in[:, i])
            posts.append(state)
            priors.append(prior)
        stack = lambda seq: {k: torch.stack([s[k] for s in seq], 1) for k in seq[0]}  # noqa: E731
        return stack(posts), stack(priors)
