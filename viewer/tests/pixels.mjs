// Statistics on a rendered frame (RGBA rows from the top, from window.helio.readPixels()).

export function decode(frame) {
  return { width: frame.width, height: frame.height, data: Buffer.from(frame.base64, 'base64') };
}

// Per-channel variance of the frame, averaged over R, G, B: 0 for a blank canvas.
export function variance({ data }) {
  let n = 0;
  const s = [0, 0, 0], q = [0, 0, 0];
  for (let i = 0; i < data.length; i += 4, n++) {
    for (let c = 0; c < 3; c++) { s[c] += data[i + c]; q[c] += data[i + c] * data[i + c]; }
  }
  return [0, 1, 2].reduce((a, c) => a + (q[c] / n - (s[c] / n) ** 2), 0) / 3;
}

const near = (d, i, rgb, tol) => Math.abs(d[i] - rgb[0]) <= tol && Math.abs(d[i + 1] - rgb[1]) <= tol && Math.abs(d[i + 2] - rgb[2]) <= tol;

// Classes: 1 shade, 2 sunlit ground, 3 building (the page's warm building colour, any lighting),
// 0 anything else (background, antialiased edges).
export function classify({ width, height, data }, colors) {
  const cls = new Uint8Array(width * height);
  for (let k = 0, i = 0; k < cls.length; k++, i += 4) {
    if (near(data, i, colors.shaded, 10)) cls[k] = 1;
    else if (near(data, i, colors.sunlit, 10)) cls[k] = 2;
    else if (data[i] > data[i + 2] + 40 && data[i] > 60) cls[k] = 3;
  }
  return cls;
}

// Along every row: shade pixels whose run ends at a building on its east side (the shade lies
// west of the building) and those whose run starts at a building on its west side (shade east
// of it); a gap of up to `gap` unclassified pixels (antialiasing) is allowed. Also the mean x of
// the shade and building pixels.
export function shadeSides(cls, width, height, gap = 2) {
  let west = 0, east = 0, sx = 0, sn = 0, bx = 0, bn = 0;
  const look = (row, x, dir) => {
    for (let k = 1; k <= gap + 1; k++) {
      const xx = x + dir * k;
      if (xx < 0 || xx >= width) return 0;
      const c = cls[row + xx];
      if (c !== 0) return c;
    }
    return 0;
  };
  for (let y = 0; y < height; y++) {
    const row = y * width;
    for (let x = 0; x < width;) {
      const c = cls[row + x];
      if (c === 3) { bx += x; bn++; }
      if (c !== 1) { x++; continue; }
      let e = x;
      while (e + 1 < width && cls[row + e + 1] === 1) e++;
      const len = e - x + 1;
      for (let k = x; k <= e; k++) sx += k;
      sn += len;
      if (look(row, e, +1) === 3) west += len;
      if (look(row, x, -1) === 3) east += len;
      x = e + 1;
    }
  }
  return { west, east, westFraction: west / Math.max(1, west + east), shadeMeanX: sx / Math.max(1, sn), buildingMeanX: bx / Math.max(1, bn), shadePixels: sn, buildingPixels: bn };
}
