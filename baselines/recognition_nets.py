"""Recognition of novel objects (ARC 2017, Table 3.3): match an observed image of a grasped object to product
images, in 1-vs-20 episodes (10 known + 10 novel candidates).

Every network here is trained from scratch on the known objects of a products set (`generators run products`):
no ImageNet weights can be downloaded here, where the thesis started its streams from ImageNet ResNet-50 features,
so in particular the "nearest neighbor" row (ImageNet features in the thesis) is a network trained on our known
objects. Images are resized to 64x64; each stream is a 4-stage CNN with global pooling and a 128-d L2-normalised
embedding; similarity is the cosine.

Variants (registered methods):
- `recog-nn`: a classifier of the known objects (their observed and product images); nearest neighbour on its
  penultimate features.
- `recog-siamese`: one stream, shared by observed and product images, trained so that an observed image is
  nearest to its object's product image (softmax over the known objects of cosine x 10, one random product view
  per object per step).
- `recog-two-stream`: the same with separate observed and product streams (no weight sharing).
- `recog-two-stream-ge`: + guided embedding: the product stream is frozen to a feature extractor trained to
  classify product images (augmented), and only the observed stream learns to map into that space.
- `recog-n-net`: + multi-anchor switch (MP): an object's similarity is that of its nearest product image (max
  over its views), in training and at test.
- `recog-k-net`: N-net + auxiliary classification (AC) of the observed image into the known objects, trained
  jointly (the classifier shapes the embedding; matching uses the embedding).
- `recog-two-stage`: K-net decides known vs novel with a threshold chosen on the validation episodes (stored in
  the checkpoint); a known query is answered by K-net among the known candidates, a novel one by N-net among
  the novel candidates.

Novelty score (every variant): the best novel candidate's similarity minus the best known candidate's (a
system knows which products it was trained on; `candidate_ids`). On generated products sets this separates known
from novel queries far better than 1 - the K-net classifier's top probability, which does no better than calling
every query known (benchmarks/recognition_nets.py measures it). Scores per candidate: the max over its
views (MP variants, and NN) or the similarity to the mean of its views' embeddings (the rest).
`shelftote train recognition --data DIR` trains them all into one checkpoint.

With `--trunk efficientnet-lite0` (the thesis's comparison: streams started from ImageNet) every stream is the
frozen ImageNet-pretrained trunk (`baselines/trunks.py`, images at 128 x 128) under a trained two-layer head, and
`recog-nn` and the guided embedding are the trunk's own pooled ImageNet features, untrained, as in the thesis
(the observed streams of two-stream + GE, N-net and K-net learn to map into that space). Unlike the thesis's
fine-tuned ResNet-50 streams the trunk stays frozen (2 CPU cores): its features are computed once per image and
per augmented copy (`--copies`), and the heads train on them. Those checkpoints are `recognition-pretrained`,
scored by the `recog-*-pretrained` methods."""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from shelftote import images
from shelftote.errors import InputError

from . import trunks
from .training import checkpoint_for, config_from, fitting, load_checkpoint, save_checkpoint
from .trunks import PRETRAINED, SCRATCH, suffix

CHECKPOINT_NAME = "recognition"
VARIANTS = ("nn", "siamese", "two-stream", "two-stream-ge", "n-net", "k-net")
GUIDED = ("two-stream-ge", "n-net", "k-net")  # observed stream trained into the guided embedding's space
SIZE = 64  # image side of the from-scratch streams
SCALE = 10.0  # cosine -> logit


@dataclass(frozen=True)
class RecognitionTrainConfig:
    epochs: int = 30
    batch: int = 32
    lr: float = 2e-3
    width: int = 32
    dim: int = 128
    seed: int = 0
    variants: tuple = VARIANTS
    trunk: str = SCRATCH  # or a name in trunks.TRUNKS: its frozen ImageNet features under trained heads
    trunk_size: int = 128  # image side fed to the trunk
    copies: int = 4  # augmented copies per training image whose trunk features are cached
    hidden: int = 128  # width of the heads on the trunk's features


def checkpoint_name(trunk: str = SCRATCH) -> str:
    """Where the networks of one trunk live: `recognition` from scratch, `recognition-pretrained` otherwise."""
    return CHECKPOINT_NAME + suffix(trunk)


def _encoder(width: int, dim: int, n_classes: int = 0):
    from torch import nn

    def stage(i, o):
        return nn.Sequential(nn.Conv2d(i, o, 3, 2, 1, bias=False), nn.BatchNorm2d(o), nn.ReLU(inplace=True),
                             nn.Conv2d(o, o, 3, 1, 1, bias=False), nn.BatchNorm2d(o), nn.ReLU(inplace=True))

    class Encoder(nn.Module):
        def __init__(self):
            super().__init__()
            w = width
            self.body = nn.Sequential(stage(3, w), stage(w, 2 * w), stage(2 * w, 4 * w), stage(4 * w, 8 * w),
                                      nn.AdaptiveAvgPool2d(1), nn.Flatten())
            self.embed = nn.Linear(8 * w, dim)
            self.classify = nn.Linear(8 * w, n_classes) if n_classes else None

        def forward(self, x):
            f = self.body(x)
            return nn.functional.normalize(self.embed(f), dim=1), (self.classify(f) if self.classify is not None else None)

    return Encoder()


def _head(channels: int, hidden: int, dim: int, n_classes: int = 0):
    """A stream on a frozen trunk: two layers from its pooled features to an L2-normalised embedding (and the
    known-object classifier where asked), the same outputs as `_encoder`'s. A head into the trunk's own space
    (dim = channels: the guided embedding's) is residual, features plus a correction that starts at zero, so
    that it begins as the ImageNet features and objects it never trained on keep theirs."""
    from torch import nn

    residual = dim == channels

    class Head(nn.Module):
        def __init__(self):
            super().__init__()
            self.body = nn.Sequential(nn.Linear(channels, hidden), nn.ReLU(inplace=True))
            self.embed = nn.Linear(hidden, dim)
            if residual:
                nn.init.zeros_(self.embed.weight), nn.init.zeros_(self.embed.bias)
            self.classify = nn.Linear(hidden, n_classes) if n_classes else None

        def forward(self, f):
            h = self.body(f)
            e = self.embed(h) + f if residual else self.embed(h)
            return nn.functional.normalize(e, dim=1), (self.classify(h) if self.classify is not None else None)

    return Head()


def _raw():
    """The trunk's own features as the embedding (no trained layer): the thesis's ImageNet nearest neighbour and
    its guided embedding's product stream."""
    from torch import nn

    class Raw(nn.Module):
        def forward(self, f):
            return nn.functional.normalize(f, dim=1), None

    return Raw()


def to_tensor(imgs: list[np.ndarray], size: int = SIZE):
    """HxWx3 uint8 images -> N x 3 x size x size float in [-1, 1]."""
    import cv2
    import torch

    arr = np.stack([cv2.resize(im, (size, size), interpolation=cv2.INTER_AREA) for im in imgs]).astype(np.float32)
    return torch.from_numpy(arr.transpose(0, 3, 1, 2).copy()) / 127.5 - 1.0


def augment(x, g):
    """Random crop (70-100 % of the side, resized back), horizontal flip and brightness / contrast jitter."""
    import torch
    import torch.nn.functional as F

    n = len(x)
    s = 0.7 + 0.3 * torch.rand(n, generator=g)
    cx, cy = (torch.rand(n, generator=g) * 2 - 1) * (1 - s), (torch.rand(n, generator=g) * 2 - 1) * (1 - s)
    flip = torch.where(torch.rand(n, generator=g) < 0.5, -1.0, 1.0)
    theta = torch.zeros(n, 2, 3)
    theta[:, 0, 0], theta[:, 1, 1], theta[:, 0, 2], theta[:, 1, 2] = s * flip, s, cx, cy
    grid = F.affine_grid(theta, list(x.shape), align_corners=False)
    x = F.grid_sample(x, grid, mode="bilinear", padding_mode="border", align_corners=False)
    gain = 0.75 + 0.5 * torch.rand(n, 1, 1, 1, generator=g)
    bias = (torch.rand(n, 1, 1, 1, generator=g) - 0.5) * 0.4
    return (x * gain + bias).clamp(-1, 1)


def pick_copy(x, g):
    """One random cached copy per item of N x copies x C trunk features (the augmentation of a frozen trunk)."""
    import torch

    return x[torch.arange(len(x)), torch.randint(x.shape[1], (len(x),), generator=g)]


@dataclass
class TrainingSet:
    known: list[int]
    obs: object  # N x 3 x S x S observed train images of known objects (with a trunk: N x copies x C features)
    obs_cls: object  # their class index (into known)
    prod: object  # M x 3 x S x S product images of known objects (with a trunk: M x copies x C)
    prod_cls: object
    files: list[str]


def trunk_features(images, trunk, copies: int, seed: int, log=print):
    """N x (1 + copies) x C: the frozen trunk's pooled features of each image and of `copies` augmented copies."""
    import torch

    g = torch.Generator().manual_seed(seed)
    t0 = time.perf_counter()
    out = [trunk.pooled(images)]
    for _ in range(copies):
        out.append(trunk.pooled(augment(images, g)))
    log(f"trunk features of {len(images)} images x {1 + copies} copies ({time.perf_counter() - t0:.0f} s)")
    return torch.stack(out, dim=1)


def object_of(rel: str) -> int:
    """The object id of a products-set image path (`observed/07-NAME/003.png`, `products/07-NAME/view-00.png`)."""
    return int(Path(rel).parent.name.split("-", 1)[0])


def read_training_set(root: Path, size: int = SIZE) -> TrainingSet:
    import torch

    root = Path(root)
    obj_path = root / "objects.json"
    if not obj_path.is_file():
        raise InputError(obj_path, "missing: not a complete products set (generators run products writes it last)")
    o = json.loads(obj_path.read_text())
    for key in ("known", "observed", "product_images"):
        if key not in o:
            raise InputError(obj_path, f"no {key!r} (written by generators run products >= this version)")
    known = [int(k) for k in o["known"]]
    cls_of = {k: i for i, k in enumerate(known)}

    obs_files = [f for f in o["observed"]["train"] if object_of(f) in cls_of]
    prod_files = [f for k in known for f in o["product_images"][str(k)]]
    if not obs_files:
        raise InputError(obj_path, "no observed train images of known objects")
    read = lambda fs: to_tensor([images.read_color(root / f) for f in fs], size)  # noqa: E731
    return TrainingSet(known, read(obs_files), torch.tensor([cls_of[object_of(f)] for f in obs_files]),
                       read(prod_files), torch.tensor([cls_of[object_of(f)] for f in prod_files]),
                       obs_files + prod_files)


def _product_bank(prod, prod_cls, n_cls: int, g):
    """One random product view per class: indices into prod."""
    import torch

    idx = []
    for c in range(n_cls):
        where = torch.nonzero(prod_cls == c).flatten()
        idx.append(where[torch.randint(len(where), (1,), generator=g)])
    return torch.cat(idx)


def _class_max(sim, prod_cls, n_cls: int):
    """B x M similarities to product images -> B x n_cls: the max over each class's images (multi-anchor)."""
    import torch

    out = torch.full((sim.shape[0], n_cls), -2.0)
    return out.scatter_reduce(1, prod_cls.expand(sim.shape[0], -1), sim, reduce="amax", include_self=True)


def stream_net(cfg: RecognitionTrainConfig, variant: str, stream: str, n_cls: int):
    """The untrained network of one stream of a variant ('ge' is the guided embedding's product stream)."""
    classes = n_cls if (variant in ("nn", "ge", "k-net") and stream == "obs") else 0
    if cfg.trunk == SCRATCH:
        return _encoder(cfg.width, cfg.dim, classes)
    if variant in ("nn", "ge"):
        return _raw()
    channels = trunks.spec(cfg.trunk).channels
    return _head(channels, cfg.hidden, channels if variant in GUIDED else cfg.dim, classes)


def _train_variant(variant: str, ts: TrainingSet, cfg: RecognitionTrainConfig, ge_state, log) -> dict:
    import torch
    import torch.nn.functional as F

    torch.manual_seed(cfg.seed)
    g = torch.Generator().manual_seed(cfg.seed)
    n_cls = len(ts.known)
    B = cfg.batch
    t0 = time.perf_counter()
    aug = augment if cfg.trunk == SCRATCH else pick_copy
    if variant in ("nn", "ge"):
        # a classifier: of observed + product images (nn), of product images only (ge: the guided embedding)
        net = stream_net(cfg, variant, "obs", n_cls)
        X = torch.cat([ts.obs, ts.prod]) if variant == "nn" else ts.prod
        Y = torch.cat([ts.obs_cls, ts.prod_cls]) if variant == "nn" else ts.prod_cls
        epochs = cfg.epochs if variant == "nn" else 3 * cfg.epochs  # product images are few: more passes
        params, nets = list(net.parameters()), {"obs": net}
    else:
        nets = {"obs": stream_net(cfg, variant, "obs", n_cls)}
        if variant == "two-stream":
            nets["prod"] = stream_net(cfg, variant, "prod", n_cls)
        params = [p for n in nets.values() for p in n.parameters()]
        X, Y, epochs = ts.obs, ts.obs_cls, cfg.epochs
        if variant in GUIDED:
            ge = stream_net(cfg, "ge", "obs", n_cls)
            if ge_state:
                ge.load_state_dict(ge_state)
            with torch.no_grad():
                prod = ts.prod if cfg.trunk == SCRATCH else ts.prod[:, 0]
                bank = ge.eval()(prod)[0]  # frozen product embeddings
    if not params:  # the trunk's own features: nothing to train
        return {"state": {k: n.state_dict() for k, n in nets.items()}, "loss": [], "wall_s": 0.0}
    steps_per_epoch = (len(X) + B - 1) // B
    opt = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=5e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=cfg.lr, total_steps=epochs * steps_per_epoch)
    history = []
    for epoch in range(epochs):
        for n in nets.values():
            n.train()
        perm = torch.randperm(len(X), generator=g)
        total = 0.0
        for i in range(0, len(X), B):
            idx = perm[i:i + B]
            x, y = aug(X[idx], g), Y[idx]
            emb, logits = nets["obs"](x)
            if variant in ("nn", "ge"):
                loss = F.cross_entropy(logits, y)
            elif variant in ("siamese", "two-stream"):
                pick = _product_bank(ts.prod, ts.prod_cls, n_cls, g)
                p_emb = nets.get("prod", nets["obs"])(aug(ts.prod[pick], g))[0]
                loss = F.cross_entropy(SCALE * emb @ p_emb.T, y)
            elif variant == "two-stream-ge":
                pick = _product_bank(ts.prod, ts.prod_cls, n_cls, g)
                loss = F.cross_entropy(SCALE * emb @ bank[pick].T, y)
            else:  # n-net, k-net: multi-anchor (nearest product image of each object)
                loss = F.cross_entropy(SCALE * _class_max(emb @ bank.T, ts.prod_cls, n_cls), y)
                if variant == "k-net":
                    loss = loss + F.cross_entropy(logits, y)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += loss.item() * len(idx)
        history.append(total / len(X))
        if epoch == epochs - 1 or (epoch + 1) % 10 == 0:
            log(f"{variant}: epoch {epoch + 1}/{epochs}: loss {history[-1]:.4f} ({time.perf_counter() - t0:.0f} s)")
    state = {k: n.state_dict() for k, n in nets.items()}
    return {"state": state, "loss": history, "wall_s": round(time.perf_counter() - t0, 1)}


def train(data: str | Path, out: str | Path, cfg: RecognitionTrainConfig, log=print) -> dict:
    """Train the variants in `cfg.variants` on the known objects of a products set; choose the two-stage
    threshold on its validation episodes (when k-net and n-net are both trained)."""
    bad = [v for v in cfg.variants if v not in VARIANTS]
    if not cfg.variants:
        raise InputError(None, f"--variants names none; choose from {', '.join(VARIANTS)}")
    if bad:
        raise InputError(None, f"unknown recognition variant {bad[0]!r}; choose from {', '.join(VARIANTS)}")
    t0 = time.perf_counter()
    root = Path(data)
    trunk = None if cfg.trunk == SCRATCH else trunks.trunk(cfg.trunk)
    ts = read_training_set(root, SIZE if trunk is None else cfg.trunk_size)
    log(f"{len(ts.known)} known objects: {len(ts.obs)} observed and {len(ts.prod)} product training images")
    if trunk is not None:
        ts = replace(ts, obs=trunk_features(ts.obs, trunk, cfg.copies, cfg.seed, log),
                     prod=trunk_features(ts.prod, trunk, cfg.copies, cfg.seed + 1, log))
    nets, losses, walls = {}, {}, {}
    ge_state = None
    if any(v in cfg.variants for v in GUIDED):
        r = _train_variant("ge", ts, cfg, None, log)
        ge_state = r["state"]["obs"]
        nets["ge"], losses["ge"], walls["ge"] = r["state"], r["loss"], r["wall_s"]
    for v in cfg.variants:
        r = _train_variant(v, ts, cfg, ge_state, log)
        nets[v], losses[v], walls[v] = r["state"], r["loss"], r["wall_s"]
    state = {f"{v}/{stream}/{k}": t for v, streams in nets.items() for stream, sd in streams.items() for k, t in sd.items()}
    config = {**asdict(cfg), "variants": list(cfg.variants), "known": ts.known,
              "trunk_sha256": trunk.sha256 if trunk is not None else None}
    threshold = None
    if "k-net" in cfg.variants and "n-net" in cfg.variants:
        model = Recognizer.from_state(config, state)
        threshold = model.choose_two_stage_threshold(root)
        log(f"two-stage known/novel threshold on validation: {threshold:.4f}")
    config["val_threshold"] = threshold
    digest = hashlib.sha256()
    for f in ts.files:
        digest.update(f.encode() + (root / f).read_bytes())
    return save_checkpoint(out, checkpoint_name(cfg.trunk), config, state,
                           {"data": str(root.resolve()), "data_sha256": digest.hexdigest(), "images": len(ts.files),
                            "val_threshold": threshold, "wall_s": round(time.perf_counter() - t0, 1),
                            "wall_s_per_variant": walls, "loss": losses})


CHECKPOINT_FIELDS = ("known", "val_threshold", "trunk_sha256")  # recorded beside the training configuration


def train_config(config: dict, where: str | Path | None = None) -> RecognitionTrainConfig:
    """The training configuration a checkpoint records (fields added since it was written take their defaults,
    the behaviour from before)."""
    return config_from(RecognitionTrainConfig, {k: v for k, v in config.items() if k not in CHECKPOINT_FIELDS}, where)


def train_from_args(data, out, a, log=print) -> dict:
    cfg = RecognitionTrainConfig(a.epochs, a.batch, a.lr, a.width, RecognitionTrainConfig.dim, a.seed,
                                 tuple(v for v in a.variants.split(",") if v), trunk=a.trunk, copies=a.copies)
    return train(data, out, cfg, log)


class Recognizer:
    """The trained streams of one checkpoint, with an embedding cache keyed by image content (product images
    recur across episodes)."""

    def __init__(self, config: dict, nets: dict, trunk=None):
        self.config, self.nets, self.trunk = config, nets, trunk
        self.train_config = train_config(config)
        self.known = [int(k) for k in config["known"]]
        self._cache: dict = {}
        self._features: dict = {}  # trunk features by image content, shared by the streams

    @classmethod
    def from_state(cls, config: dict, state: dict, where: str | Path | None = None) -> "Recognizer":
        cfg = train_config(config, where)
        n_cls = len(config["known"])
        keys = {k.rsplit("/", 1)[0] for k in state}
        trunk = None
        if cfg.trunk != SCRATCH:  # the untrained streams: the trunk's own features
            trunk = trunks.trunk(cfg.trunk)
            if config.get("trunk_sha256") != trunk.sha256:
                raise InputError(where, f"trained on {cfg.trunk} weights of sha256 {str(config.get('trunk_sha256'))[:12]}, "
                                        f"but the installed ones are {trunk.sha256[:12]}")
            keys |= {"nn/obs"} if "nn" in cfg.variants else set()
            keys |= {"ge/obs"} if any(v in cfg.variants for v in GUIDED) else set()
        nets: dict = {}
        for key in sorted(keys):
            v, stream = key.split("/")
            net = stream_net(cfg, v, stream, n_cls)
            net.load_state_dict({k.split("/", 2)[2]: t for k, t in state.items() if k.startswith(key + "/")})
            nets[key] = net.eval()
        return cls(config, nets, trunk)

    @classmethod
    def load(cls, checkpoint: Path) -> "Recognizer":
        ck = load_checkpoint(checkpoint, "recognition --data DIR")
        with fitting(checkpoint):
            return cls.from_state(ck["config"], ck["state"], checkpoint)

    def _stream(self, variant: str, stream: str) -> str:
        """Which network embeds `stream` ('obs' or 'prod') images for `variant`."""
        if stream == "prod":
            if variant in ("two-stream-ge", "n-net", "k-net"):
                return "ge/obs"
            if variant == "two-stream":
                return "two-stream/prod"
        return f"{variant}/obs"

    def embed(self, key: str, imgs: list[np.ndarray]):
        """(N x dim embeddings, N x classes logits or None) for images, cached by content."""
        import torch

        hashes = [hashlib.sha1(im.tobytes()).hexdigest() + key for im in imgs]
        todo = [i for i, h in enumerate(hashes) if h not in self._cache]
        if todo:
            with torch.no_grad():
                e, lg = self.nets[key](self._inputs([imgs[i] for i in todo]))
            for j, i in enumerate(todo):
                self._cache[hashes[i]] = (e[j].numpy(), None if lg is None else lg[j].numpy())
        emb = np.stack([self._cache[h][0] for h in hashes])
        lg = [self._cache[h][1] for h in hashes]
        return emb, (None if lg[0] is None else np.stack(lg))

    def _inputs(self, imgs: list[np.ndarray]):
        """What a stream takes: the images, or with a trunk its pooled features (computed once per image)."""
        import torch

        if self.trunk is None:
            return to_tensor(imgs)
        hashes = [hashlib.sha1(im.tobytes()).hexdigest() for im in imgs]
        todo = [i for i, h in enumerate(hashes) if h not in self._features]
        if todo:
            f = self.trunk.pooled(to_tensor([imgs[i] for i in todo], self.train_config.trunk_size))
            for j, i in enumerate(todo):
                self._features[hashes[i]] = f[j]
        return torch.stack([self._features[h] for h in hashes])

    def scores(self, variant: str, episode) -> tuple[np.ndarray, float, np.ndarray | None]:
        """(per-candidate similarity, novelty, class logits of the query or None)."""
        q, q_logits = self.embed(self._stream(variant, "obs"), [episode["query"]])
        prod_key = self._stream(variant, "prod")
        multi_anchor = variant in ("nn", "n-net", "k-net")
        s = []
        for views in episode["candidates"]:
            e, _ = self.embed(prod_key, list(views))
            if multi_anchor:
                s.append(float((e @ q[0]).max()))
            else:
                m = e.mean(axis=0)
                s.append(float(m @ q[0] / max(np.linalg.norm(m), 1e-9)))
        s = np.array(s)
        return s, self.novelty(s, episode.get("candidate_ids")), q_logits[0] if q_logits is not None else None

    def novelty(self, s: np.ndarray, candidate_ids) -> float:
        """How much better the best novel candidate matches than the best known one (the network knows which
        candidates it was trained on); 1 - the best similarity where the candidates are all of one kind."""
        if candidate_ids is not None and len(s):
            known = np.array([int(c) in self.known for c in candidate_ids])
            if known.any() and not known.all():
                return float(s[~known].max() - s[known].max())
        return float(1.0 - s.max()) if len(s) else 0.0

    def two_stage(self, episode, threshold: float) -> tuple[np.ndarray, float]:
        k_s, novelty, _ = self.scores("k-net", episode)
        known = np.array([int(c) in self.known for c in episode["candidate_ids"]])
        if novelty <= threshold:  # known: K-net among the known candidates
            s = np.where(known, k_s, -2.0)
        else:  # novel: N-net among the novel candidates
            n_s, _, _ = self.scores("n-net", episode)
            s = np.where(known, -2.0, n_s)
        return s, novelty

    def choose_two_stage_threshold(self, root: Path) -> float:
        from eval.recognition import choose_threshold
        from shelftote.episodes import episode_inputs

        val = list(episode_inputs(root, ("val",)))
        if not val:
            raise InputError(Path(root) / "episodes.json", "no validation episodes to choose the threshold on")
        nov = [self.scores("k-net", ep)[1] for _, ep in val]
        return choose_threshold(np.array(nov), np.array([e["query_known"] for e, _ in val]))


_LOADED: dict = {}


class _RecognitionMethod:
    task = "recognition"
    name = ""  # recog-VARIANT, with the trunk's suffix
    variant = ""
    trunk = SCRATCH

    def __init__(self, checkpoint: str | Path | None = None):
        self.checkpoint = Path(checkpoint) if checkpoint else checkpoint_for(checkpoint_name(self.trunk))

    def weights(self) -> list[Path]:
        return [self.checkpoint]

    def _model(self) -> Recognizer:
        # one load (and one embedding cache) shared by the variants of a run; a checkpoint rewritten since
        # (retrained in the same process) has another modification time and is loaded again
        st = self.checkpoint.stat() if self.checkpoint.is_file() else None
        key = (str(self.checkpoint.resolve()), st and st.st_mtime_ns, st and st.st_size)
        if key not in _LOADED:
            if len(_LOADED) >= 2:  # the from-scratch and the pretrained checkpoints of one comparison
                _LOADED.pop(next(iter(_LOADED)))
            _LOADED[key] = Recognizer.load(self.checkpoint)
        model = _LOADED[key]
        trunk_flag = "" if self.trunk == SCRATCH else f" --trunk {self.trunk}"
        if model.train_config.trunk != self.trunk:
            raise InputError(self.checkpoint, f"holds networks on the {model.train_config.trunk!r} trunk, not "
                                              f"{self.name}'s {self.trunk!r}")
        need = ("k-net", "n-net") if self.variant == "two-stage" else (self.variant,)
        missing = [v for v in need if v not in model.config["variants"]]
        if missing:
            raise InputError(self.checkpoint, f"has no {missing[0]!r} network; train it with `shelftote train "
                                              f"recognition --data DIR{trunk_flag} --variants {','.join(need)}`")
        return model

    def predict(self, episode):
        model = self._model()
        if self.variant == "two-stage":
            return model.two_stage(episode, model.config["val_threshold"])
        s, novelty, _ = model.scores(self.variant, episode)
        return s, novelty


def _method(variant: str, doc: str, trunk: str = SCRATCH):
    name = f"recog-{variant}{suffix(trunk)}"
    return type(f"Recog_{name.removeprefix('recog-').replace('-', '_')}", (_RecognitionMethod,),
                {"name": name, "variant": variant, "trunk": trunk, "__doc__": doc})


RecogNN = _method("nn", "Recognition (Table 3.3 'nearest neighbor'): features of a classifier of the known objects.")
RecogSiamese = _method("siamese", "Recognition (Table 3.3 'Siamese'): one shared stream for observed and product images.")
RecogTwoStream = _method("two-stream", "Recognition (Table 3.3 'two-stream'): separate observed and product streams.")
RecogTwoStreamGE = _method("two-stream-ge", "Recognition (Table 3.3 'two-stream + GE'): product stream frozen to a "
                                            "product-image feature extractor.")
RecogNNet = _method("n-net", "Recognition (Table 3.3 'two-stream + GE + MP (N-net)'): nearest product image as anchor.")
RecogKNet = _method("k-net", "Recognition (Table 3.3 'N-net + AC (K-net)'): N-net with an auxiliary known-object "
                             "classifier.")
RecogTwoStage = _method("two-stage", "Recognition (Table 3.3 'two-stage K-net + N-net'): K-net known/novel gate "
                                     "(threshold chosen on val).")

RecogNNPretrained = _method("nn", "Recognition (Table 3.3 'nearest neighbor', as the thesis): nearest neighbour on "
                                  "ImageNet features (EfficientNet-Lite0, pooled).", PRETRAINED)
RecogSiamesePretrained = _method("siamese", "recog-siamese on a frozen ImageNet-pretrained trunk.", PRETRAINED)
RecogTwoStreamPretrained = _method("two-stream", "recog-two-stream on a frozen ImageNet-pretrained trunk.", PRETRAINED)
RecogTwoStreamGEPretrained = _method("two-stream-ge", "recog-two-stream-ge with the thesis's guided embedding: the "
                                                      "product stream is the trunk's ImageNet features.", PRETRAINED)
RecogNNetPretrained = _method("n-net", "recog-n-net on a frozen ImageNet-pretrained trunk (ImageNet product "
                                       "stream).", PRETRAINED)
RecogKNetPretrained = _method("k-net", "recog-k-net on a frozen ImageNet-pretrained trunk.", PRETRAINED)
RecogTwoStagePretrained = _method("two-stage", "recog-two-stage on a frozen ImageNet-pretrained trunk.", PRETRAINED)

# every recognition method by name (registered as the method table `recognition`)
METHODS = {m.name: m for m in (RecogNN, RecogSiamese, RecogTwoStream, RecogTwoStreamGE, RecogNNet, RecogKNet,
                                 RecogTwoStage, RecogNNPretrained, RecogSiamesePretrained, RecogTwoStreamPretrained,
                                 RecogTwoStreamGEPretrained, RecogNNetPretrained, RecogKNetPretrained,
                                 RecogTwoStagePretrained)}
