// One colour per curve, stable by position (Plotly's default palette, readable on white).
export const PALETTE = [
  "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
  "#bcbd22", "#17becf",
];

export function colorAt(i: number): string {
  return PALETTE[i % PALETTE.length];
}
