"""The renderer's output, pinned: checksums of frames recorded before the renderer was restructured.

The image, the label image and the ground-truth visibility of a few frames of three sequences (default,
clean and aliased options) are hashed and compared with the values recorded on the renderer as it was
before it was split into modules and given its fast path; the fast path (no label image) must give the
same image and the same truth.
"""

import hashlib

import pytest

from handposture.model import load_hand_model
from handposture.render import GloveRenderer, RenderOptions, default_camera
from handposture.sequences import make_sequence

#: (kind, seed, options) -> sha256 prefixes of (images, label images, visibility) of frames 0, 3, 6, 9.
REFERENCE = {
    ("wander", 0, "default"):
        ("d841a01c2fb709c3b50eb29f", "33ab08cf14cea772bef68fc6", "7b8327036a30c8bc3592dac6"),
    ("pinch", 3, "clean"):
        ("ead9ac46d54b0bec3000b71c", "0278a427e7dcc580df7bfbc9", "e8a564ac25838131602db15f"),
    ("fist", 1, "aliased"):
        ("985d99e17bf8ab0878e059b2", "ba368b1de1375b0396948ae7", "b23ec99a6f935c305e5856a5"),
    ("wave", 5, "default"):
        ("5220d869c1b516852d538421", "d2d1fe32a2afd0a9987222e2", "f844c773c3f7697dad80b29a"),
}

OPTIONS = {"default": RenderOptions(), "clean": RenderOptions.clean(),
           "aliased": RenderOptions(antialias=False)}


def digests(kind: str, seed: int, options: str, labels: bool = True) -> tuple[str, str, str]:
    model, camera = load_hand_model(), default_camera()
    sequence = make_sequence(kind, model, camera, 12, seed=seed)
    renderer = GloveRenderer(model, camera, OPTIONS[options], seed=seed)
    images, label_images, visibility = hashlib.sha256(), hashlib.sha256(), hashlib.sha256()
    for i in range(0, 12, 3):
        kwargs = {} if labels else {"labels": False}
        out = renderer.render(sequence.posture(i), frame=i, time_s=sequence.time_s(i), **kwargs)
        images.update(out.image_bgr.tobytes())
        if labels:
            label_images.update(out.labels.tobytes())
        visibility.update(repr(sorted(out.truth.visible.items())).encode())
        visibility.update(repr(out.truth.occluded).encode())
    return images.hexdigest()[:24], label_images.hexdigest()[:24], visibility.hexdigest()[:24]


@pytest.mark.parametrize("key", sorted(REFERENCE))
def test_render_matches_recorded_checksums(key):
    assert digests(*key) == REFERENCE[key]


@pytest.mark.parametrize("key", [("wander", 0, "default"), ("fist", 1, "aliased")])
def test_render_without_labels_gives_the_same_image_and_truth(key):
    image, _, visibility = digests(*key, labels=False)
    assert (image, visibility) == (REFERENCE[key][0], REFERENCE[key][2])


def test_render_without_labels_returns_no_label_image():
    model, camera = load_hand_model(), default_camera()
    sequence = make_sequence("pinch", model, camera, 3, seed=2)
    renderer = GloveRenderer(model, camera, RenderOptions(), seed=2)
    fast = renderer.render(sequence.posture(1), frame=1, time_s=sequence.time_s(1), labels=False)
    full = renderer.render(sequence.posture(1), frame=1, time_s=sequence.time_s(1))
    assert fast.labels is None
    assert full.labels.shape == (camera.height_px, camera.width_px)
    assert fast.truth.visible == full.truth.visible
    assert max(full.truth.visible.values()) > 0.5  # something is seen, so the equality says something
